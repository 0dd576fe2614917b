"""A hierarchical normal model with an exact posterior, for the pooled filter's tests and the
evidence-error benchmark (benchmarks/evidence_error.py).

y_jk = mu + u_j + N(0, sigma^2), u_j ~ N(0, tau^2), sigma known; mu uniform on (-3, 3), tau
uniform on (0, 2), the u_j under the space's population prior truncated at 8. Centred: the
first parameter is the groups' mean m = mu + mean(u) (uniform on (-3, 3)) and the effects
v_j = u_j - mean(u) sum to zero; the data keep the posterior far from m's bounds, so it is the
same model with mu flat, and tau and the evidence are the same.
"""

import numpy as np

from sintercal.calibration import Experiment, ParameterSpace


def problem(seed=3, centred=False):
    """y_jk = mu + u_j + N(0, sigma^2), u_j ~ N(0, tau^2), sigma known: integrating the u_j out
    analytically leaves ybar_j ~ N(mu, tau^2 + sigma^2 / n_j), so the posterior of (mu, tau)
    and the evidence follow from a two-dimensional quadrature. ``centred``: the space of the
    groups' mean and the centred effects (the last one derived), and their posterior means."""
    rng = np.random.default_rng(seed)
    sigma, tau_true, mu_true = 0.1, 0.5, 0.3
    sizes = [6, 9, 4, 7]
    effects = rng.normal(0.0, tau_true, len(sizes))
    data = [mu_true + u + rng.normal(0.0, sigma, n) for u, n in zip(effects, sizes)]
    bound = 8.0
    names = [f"u_{j}" for j in range(len(sizes))]
    derived = names[-1] if centred else None
    reach = {n: (len(names) - 1) * bound if n == derived else bound for n in names}
    space = ParameterSpace([{"name": "m" if centred else "mu", "lower": -3.0, "upper": 3.0},
                            {"name": "tau", "lower": 0.0, "upper": 2.0},
                            *({"name": n, "lower": -reach[n], "upper": reach[n]} for n in names)],
                           population={"spread": "tau", "effects": names, "bound": bound,
                                       "derived": derived})
    obs = [Experiment(f"g{j}", np.arange(len(y), dtype=float), ("y",), y,
                      noise={"kind": "fixed", "sigma": sigma}) for j, y in enumerate(data)]

    def model(theta):
        return {f"g{j}": (np.arange(len(y), dtype=float),
                          np.repeat((theta[:, 0] + theta[:, 2 + j])[:, None, None], len(y), axis=2))
                for j, y in enumerate(data)}

    # quadrature of p(mu, tau | y) with the u_j integrated out (their truncation at 8 >= 4 tau_max
    # removes < 1e-4 of the mass)
    mu = np.linspace(-3.0, 3.0, 1201)
    tau = np.linspace(1e-4, 2.0, 1200)
    M, T = np.meshgrid(mu, tau, indexing="ij")
    log_post = np.zeros_like(M)
    log_c = 0.0
    shrink_num = []
    for y in data:
        n, ybar = len(y), float(np.mean(y))
        var = T ** 2 + sigma ** 2 / n
        log_post += -0.5 * (ybar - M) ** 2 / var - 0.5 * np.log(2 * np.pi * var)
        log_c += (-0.5 * (n - 1) * np.log(2 * np.pi * sigma ** 2) - 0.5 * np.log(n)
                  - 0.5 * np.sum((y - ybar) ** 2) / sigma ** 2)
        shrink_num.append((T ** 2 / var) * (ybar - M))  # E[u_j | mu, tau, y]
    peak = log_post.max()
    p = np.exp(log_post - peak)
    dmu, dtau = mu[1] - mu[0], tau[1] - tau[0]
    z = p.sum() * dmu * dtau
    def mean(x):
        return float((p * x).sum() * dmu * dtau / z)

    truth = {"mu": mean(M), "tau": mean(T), "effects": [mean(s) for s in shrink_num],
             "log_z": float(np.log(z) + peak + log_c - np.log(6.0) - np.log(2.0))}
    if centred:  # E[m] = E[mu + mean_j E u_j], E[v_j] = E[E u_j - mean_i E u_i]
        shrunk_mean = sum(shrink_num) / len(shrink_num)
        truth.update(m=mean(M + shrunk_mean), effects=[mean(s - shrunk_mean) for s in shrink_num])
    return space, obs, model, truth


#: the groups' covariate of :func:`problem_with_trend` (summing to zero)
COVARIATE = np.array([-1.0, -0.6, -0.2, 0.2, 0.6, 1.0])


def _trend_data(seed):
    """sigma and the six groups' data of :func:`problem_with_trend`."""
    rng = np.random.default_rng(seed)
    sigma, tau_true, mu_true, beta_true = 0.1, 0.5, 0.3, 0.8
    sizes = [6, 9, 4, 7, 5, 8]
    effects = rng.normal(0.0, tau_true, len(sizes))
    return sigma, [mu_true + beta_true * xj + u + rng.normal(0.0, sigma, n)
                   for xj, u, n in zip(COVARIATE, effects, sizes)]


def tau_marginal_with_trend(seed=5, n_grid=200001):
    """The exact posterior density of tau in :func:`problem_with_trend` on a fine grid, the line
    integrated out in closed form (generalised least squares under its flat prior, whose box the
    data keep far away): ``(tau[n_grid], density[n_grid])``, normalised on the grid."""
    sigma, data = _trend_data(seed)
    x = COVARIATE
    n = np.array([len(y) for y in data])
    ybar = np.array([np.mean(y) for y in data])
    tau = np.linspace(1e-6, 2.0, n_grid)
    w = 1.0 / (tau[:, None] ** 2 + sigma ** 2 / n[None])
    a11, a12, a22 = w.sum(1), (w * x).sum(1), (w * x * x).sum(1)
    b1, b2 = (w * ybar).sum(1), (w * x * ybar).sum(1)
    det = a11 * a22 - a12 ** 2
    mu, beta = (a22 * b1 - a12 * b2) / det, (a11 * b2 - a12 * b1) / det
    r = ybar[None] - mu[:, None] - beta[:, None] * x[None]
    log_p = -0.5 * (w * r * r).sum(1) + 0.5 * np.log(w).sum(1) - 0.5 * np.log(det)
    p = np.exp(log_p - log_p.max())
    return tau, p / p.sum()


def problem_with_trend(seed=5, centred=False):
    """y_jk = mu + beta x_j + u_j + N(0, sigma^2), u_j ~ N(0, tau^2), six groups at the
    covariates :data:`COVARIATE`, sigma known; mu uniform on (-3, 3), beta on (-4, 4) (the slope
    last in the space), tau on (0, 2). Integrating the u_j out leaves
    ybar_j ~ N(mu + beta x_j, tau^2 + sigma^2 / n_j): the posterior and the evidence follow from a
    three-dimensional quadrature. ``centred``: the space of the groups' own least-squares line
    (intercept m, slope b) and the effects about it (summing to zero and orthogonal to x: the last
    two derived), the population line integrated out under a flat prior; the data keep the
    posterior far from the line's bounds, so it is the same model with (mu, beta) flat."""
    sigma, data = _trend_data(seed)
    x = COVARIATE
    sizes = [len(y) for y in data]
    bound, slope_bound = 8.0, 4.0
    names = [f"u_{j}" for j in range(len(sizes))]
    population = {"spread": "tau", "effects": names, "bound": bound}
    reach = dict.fromkeys(names, bound)
    if centred:
        from sintercal.centring import derived_bounds

        population.update(derived=names[-1], derived_trend=names[-2], covariate=x.tolist())
        reach.update(zip(names[-2:], derived_bounds(bound, len(names), x)))
    space = ParameterSpace([{"name": "m" if centred else "mu", "lower": -3.0, "upper": 3.0},
                            {"name": "tau", "lower": 0.0, "upper": 2.0},
                            *({"name": n, "lower": -reach[n], "upper": reach[n]} for n in names),
                            {"name": "b" if centred else "beta", "lower": -slope_bound, "upper": slope_bound}],
                           population=population)
    obs = [Experiment(f"g{j}", np.arange(len(y), dtype=float), ("y",), y,
                      noise={"kind": "fixed", "sigma": sigma}) for j, y in enumerate(data)]

    def model(theta):
        return {f"g{j}": (np.arange(len(y), dtype=float),
                          np.repeat((theta[:, 0] + theta[:, -1] * x[j] + theta[:, 2 + j])[:, None, None],
                                    len(y), axis=2))
                for j, y in enumerate(data)}

    mu = np.linspace(-3.0, 3.0, 241)
    beta = np.linspace(-slope_bound, slope_bound, 241)
    tau = np.linspace(1e-4, 2.0, 240)
    M, B, T = np.meshgrid(mu, beta, tau, indexing="ij")
    log_post = np.zeros_like(M)
    log_c = 0.0
    for xj, y in zip(x, data):
        n, ybar = len(y), float(np.mean(y))
        var = T ** 2 + sigma ** 2 / n
        log_post += -0.5 * (ybar - M - B * xj) ** 2 / var - 0.5 * np.log(2 * np.pi * var)
        log_c += (-0.5 * (n - 1) * np.log(2 * np.pi * sigma ** 2) - 0.5 * np.log(n)
                  - 0.5 * np.sum((y - ybar) ** 2) / sigma ** 2)
    peak = log_post.max()
    p = np.exp(log_post - peak)
    cell = (mu[1] - mu[0]) * (beta[1] - beta[0]) * (tau[1] - tau[0])
    z = p.sum() * cell

    def mean(q):
        return float((p * q).sum() * cell / z)

    # E[u_j | mu, beta, tau, y] = tau^2 / var_j (ybar_j - mu - beta x_j), averaged over the posterior
    shrunk = np.array([mean((T ** 2 / (T ** 2 + sigma ** 2 / len(y))) * (np.mean(y) - M - B * xj))
                       for xj, y in zip(x, data)])
    truth = {"mu": mean(M), "beta": mean(B), "tau": mean(T), "effects": shrunk.tolist(),
             "log_z": float(np.log(z) + peak + log_c - np.log(6.0) - np.log(2.0) - np.log(2 * slope_bound))}
    if centred:  # the groups' line is (mu, beta) plus the least-squares line of their effects
        design = np.c_[np.ones_like(x), x]
        coef = np.linalg.solve(design.T @ design, design.T @ shrunk)
        truth.update(m=truth["mu"] + coef[0], b=truth["beta"] + coef[1],
                     effects=(shrunk - design @ coef).tolist())
    return space, obs, model, truth
