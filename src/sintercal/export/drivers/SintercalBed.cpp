// SintercalBed: a small layer of particles with the calibrated species, settled under gravity on a
// wall and heated by a scanned laser spot; writes the densification over time (sintercal export).
//
//   ./SintercalBed parameters.txt RUN out.csv [N_PARTICLES=100] [SETTLE_TIME_S=0.05]
//                  [SINTER_TIME_S=20 pulse durations] [SPOT_RADIUS_IN_R=2]
//
// Stage 1 (settling): the particles fall onto the bottom wall of a box under gravity with a stiff,
// non-sintering contact (k1 such that the weight of three particles compresses a contact by 1e-3 R).
// The calibrated k1 cannot carry the weight: m g / k1 is many radii for the shipped posteriors.
// Stage 2 (sintering): gravity off, every contact switched to the calibrated species with its plastic
// overlap relaxed to the current overlap (as the pair's initial neck), kernel conduction on. A spot
// of radius w dwells the pulse duration on each point of a raster over the top surface; a particle
// whose top lies within one diameter of the bed's top absorbs G (E_in/t_L) e(0) exp(-2 rho^2/w^2)
// (rho: horizontal distance to the spot centre, e(0): the pair table's absorbed fraction at touching
// contact, r = 0, the mean of the two particles').
// Convection and radiation per particle by exponential Euler. Thermal expansion grows the radii
// (MercuryDPM recomputes the mass from the density, as in the fork's laser drivers), and k1 is
// softened at the bed's mean temperature (one species for all contacts). SI units, kelvin.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <random>
#include <string>

#include "Mercury3D.h"
#include "Particles/ThermalParticle.h"
#include "Walls/InfiniteWall.h"
#include "SintercalSpecies.h"

using sintercal::SinterSpecies;

class SintercalBed : public Mercury3D {
public:
    SintercalBed(const sintercal::Parameters& p, const std::string& out, unsigned n, double settle, double sinter,
                 double spot) : p_(p), out_(out), n_(n), settle_(settle), spot_(spot) {
        sintercal::quietSetup(*this, "SintercalBed");
        r0_ = p("radius");
        mass_ = p("mass");
        side_ = std::ceil(std::sqrt(n / 2.0)) * 2.0 * r0_ * 1.05; // about two layers
        setDomain(Vec3D(0.0, 0.0, 0.0), Vec3D(side_, side_, 2.0 * r0_ * (n / (side_ * side_ / (4.0 * r0_ * r0_)) + 4.0)));
        setGravity(Vec3D(0.0, 0.0, -9.81));

        // settling contact: stiff, linear (k2max = k1), no sintering, restitution 0.1
        const double kSettle = 3.0 * mass_ * 9.81 / (1e-3 * r0_);
        SinterSpecies s = sintercal::calibratedSpecies(p);
        s.setStiffnessAndRestitutionCoefficient(kSettle, 0.1, mass_);
        s.setUnloadingStiffnessMax(kSettle * (1.0 + 1e-9));
        s.setCohesionStiffness(0.0);
        s.setSinterRate(0.0);
        s.setSinterType(SINTER_APPROACH::FRENKEL); // rate 0 while settling
        species_ = speciesHandler.copyAndAddObject(s);

        const double tcSettle = s.getCollisionTime(mass_);
        dt_ = std::min(p("timeStep"), tcSettle / 50.0);
        setTimeStep(dt_);
        setTimeMax(settle_ + sinter);
        setSaveCount(1000000000);
        tChamber_ = p("chamberTemperature");
        laserPower_ = p("laserGain") * p("laserEnergy") / p("pulseDuration");
        const double r0 = p("absorptionStart"), dr = p("absorptionStep");
        eContact_ = 0.5 * (sintercal::interpolate(p.array("absorptionParticle1"), r0, dr, 0.0)
                           + sintercal::interpolate(p.array("absorptionParticle2"), r0, dr, 0.0));
        writeEvery_ = std::max(1u, static_cast<unsigned>(std::round(0.1 * p("pulseDuration") / dt_)));
        settleWriteEvery_ = std::max(1u, static_cast<unsigned>(std::round(settle_ / 50.0 / dt_)));
    }

    void setupInitialConditions() override {
        InfiniteWall w;
        w.setSpecies(species_);
        w.set(Vec3D(0.0, 0.0, -1.0), Vec3D(0.0, 0.0, 0.0));
        wallHandler.copyAndAddObject(w);
        w.set(Vec3D(-1.0, 0.0, 0.0), Vec3D(0.0, 0.0, 0.0));
        wallHandler.copyAndAddObject(w);
        w.set(Vec3D(1.0, 0.0, 0.0), Vec3D(side_, 0.0, 0.0));
        wallHandler.copyAndAddObject(w);
        w.set(Vec3D(0.0, -1.0, 0.0), Vec3D(0.0, 0.0, 0.0));
        wallHandler.copyAndAddObject(w);
        w.set(Vec3D(0.0, 1.0, 0.0), Vec3D(0.0, side_, 0.0));
        wallHandler.copyAndAddObject(w);
        // a loose cubic lattice with a little disorder, falling onto the wall
        std::mt19937 rng(12345);
        std::uniform_real_distribution<double> jitter(-0.02 * r0_, 0.02 * r0_);
        const unsigned perRow = static_cast<unsigned>(std::floor(side_ / (2.2 * r0_)));
        ThermalParticle q;
        q.setSpecies(species_);
        q.setRadius(r0_);
        q.setTemperature(tChamber_);
        for (unsigned i = 0; i < n_; ++i) {
            const unsigned ix = i % perRow, iy = (i / perRow) % perRow, iz = i / (perRow * perRow);
            q.setPosition(Vec3D(1.1 * r0_ + 2.2 * r0_ * ix + jitter(rng), 1.1 * r0_ + 2.2 * r0_ * iy + jitter(rng),
                                1.2 * r0_ + 2.4 * r0_ * iz));
            particleHandler.copyAndAddObject(q);
        }
        csv_.open(out_);
        if (!csv_) p_.fail("cannot write " + out_);
        csv_ << "time_s,stage,contacts,neck_ratio,solid_fraction,bed_height_m,mean_temperature_K,"
                "max_temperature_K,spot_x_m,spot_y_m\n";
        csv_ << std::setprecision(10);
    }

    void actionsAfterTimeStep() override {
        const double t = getTime() + dt_; // the state at the end of this step
        if (!sintering_ && t >= settle_) startSintering();
        if (sintering_) heatStep(t);
        const unsigned every = sintering_ ? writeEvery_ : settleWriteEvery_;
        if ((getNumberOfTimeSteps() + 1) % every == 0) write(t);
    }

private:
    void startSintering() {
        sintering_ = true;
        setGravity(Vec3D(0.0, 0.0, 0.0));
        k1_ = p_("loadingStiffness");
        sintercal::setCalibratedContact(*species_, p_);
        species_->setThermalConductivity(p_("thermalConductivity"));
        for (BaseParticle* b : particleHandler) b->setVelocity(Vec3D(0.0, 0.0, 0.0));
        // each contact starts relaxed: k1 (1 + dk p)(delta - p) = f_s D solved for p (the pair's rule)
        for (BaseInteraction* i : interactionHandler) {
            auto* c = dynamic_cast<SinterLinInteraction*>(i);
            const auto* pi = dynamic_cast<const BaseParticle*>(c == nullptr ? nullptr : c->getP());
            const auto* pj = dynamic_cast<const BaseParticle*>(c == nullptr ? nullptr : c->getI());
            if (pi == nullptr || pj == nullptr || c->getOverlap() <= 0.0) continue; // walls: none
            const double d = 2.0 * pi->getRadius() * pj->getRadius() / (pi->getRadius() + pj->getRadius());
            const double k2 = p_("unloadingStiffnessMax");
            const double star = k2 / (k2 - k1_) * p_("penetrationDepthMax") * d;
            const double dk = (k2 / k1_ - 1.0) / star;
            const double d0 = c->getOverlap();
            const double a = -dk, bq = dk * d0 - 1.0, cq = d0 - p_("sinterAdhesion") * d / k1_;
            const double disc = std::sqrt(std::max(bq * bq - 4.0 * a * cq, 0.0));
            const double q = bq < 0.0 ? 2.0 * cq / (-bq + disc) : (-bq - disc) / (2.0 * a);
            c->setPlasticOverlap(std::min(std::max(std::min(q, star), 0.0), d0));
        }
        sinterStart_ = getTime() + dt_;
    }

    double topOfBed() const {
        double top = 0.0;
        for (const BaseParticle* b : particleHandler) top = std::max(top, b->getPosition().Z + b->getRadius());
        return top;
    }

    void spotCentre(double t, double& x, double& y) const {
        // raster: one dwell of t_L per point, points a spot radius apart, rows along x
        const double step = spot_ * r0_;
        const unsigned perRow = std::max(1u, static_cast<unsigned>(std::floor(side_ / step)));
        const unsigned k = static_cast<unsigned>(std::floor((t - sinterStart_) / p_("pulseDuration")));
        x = step * (0.5 + k % perRow);
        y = step * (0.5 + (k / perRow) % perRow);
    }

    void heatStep(double t) {
        using sintercal::stefanBoltzmann;
        double sx, sy;
        spotCentre(t - dt_, sx, sy);
        const double top = topOfBed(), w = spot_ * r0_;
        const double h = p_("convection"), eps = p_("emissivity"), c = p_("heatCapacity");
        const double alpha = p_("thermalExpansion");
        const double env4 = std::pow(tChamber_, 4);
        double sum = 0.0;
        for (BaseParticle* b : particleHandler) {
            auto* tp = dynamic_cast<ThermalParticle*>(b);
            const Vec3D x = b->getPosition();
            double in = 0.0;
            if (x.Z + b->getRadius() > top - 2.0 * r0_) {
                const double rho2 = (x.X - sx) * (x.X - sx) + (x.Y - sy) * (x.Y - sy);
                in = laserPower_ * eContact_ * std::exp(-2.0 * rho2 / (w * w)) * dt_;
            }
            const double temp = tp->getTemperature();
            const double area = 4.0 * constants::pi * b->getRadius() * b->getRadius();
            const double q = h * area * (tChamber_ - temp) + eps * stefanBoltzmann * area * (env4 - std::pow(temp, 4));
            const double mcp = b->getMass() * c;
            const double phi = sintercal::relaxationFactor(
                (h * area + 4.0 * eps * stefanBoltzmann * area * std::pow(temp, 3)) * dt_ / mcp);
            const double next = temp + (q * phi * dt_ + in) / mcp;
            tp->setTemperature(next);
            b->setRadius(r0_ * (1.0 + alpha * (next - tChamber_)));
            sum += next;
        }
        const double mean = sum / particleHandler.getNumberOfObjects();
        species_->setLoadingStiffness(sintercal::softenedStiffness(k1_, mean, p_("meltingTemperature"),
                                                                   p_("softeningRange")));
    }

    void write(double t) {
        double overlap = 0.0, volume = 0.0, tSum = 0.0, tMax = 0.0;
        unsigned contacts = 0;
        for (const BaseInteraction* i : interactionHandler) {
            if (i->getOverlap() > 0.0 && dynamic_cast<const BaseParticle*>(i->getI()) != nullptr) {
                overlap += i->getOverlap();
                ++contacts;
            }
        }
        for (const BaseParticle* b : particleHandler) {
            volume += 4.0 / 3.0 * constants::pi * std::pow(b->getRadius(), 3);
            const double temp = dynamic_cast<const ThermalParticle*>(b)->getTemperature();
            tSum += temp;
            tMax = std::max(tMax, temp);
        }
        const double top = topOfBed();
        const double neck = contacts ? std::sqrt(overlap / contacts / particleHandler.getMeanRadius()) : 0.0;
        double sx = 0.0, sy = 0.0;
        if (sintering_) spotCentre(t - dt_, sx, sy);
        csv_ << t << ',' << (sintering_ ? "sinter" : "settle") << ',' << contacts << ',' << neck << ','
             << volume / (side_ * side_ * top) << ',' << top << ',' << tSum / particleHandler.getNumberOfObjects()
             << ',' << tMax << ',' << sx << ',' << sy << '\n';
    }

    const sintercal::Parameters& p_;
    std::string out_;
    std::ofstream csv_;
    unsigned n_;
    double settle_, spot_;
    SinterSpecies* species_ = nullptr;
    bool sintering_ = false;
    double r0_ = 0.0, mass_ = 0.0, side_ = 0.0, dt_ = 0.0, tChamber_ = 0.0, laserPower_ = 0.0, eContact_ = 0.0;
    double k1_ = 0.0, sinterStart_ = 0.0;
    unsigned writeEvery_ = 1, settleWriteEvery_ = 1;
};

int main(int argc, char* argv[]) {
    if (argc < 4 || argc > 8) {
        std::cerr << "usage: " << argv[0] << " PARAMETER_FILE RUN OUT_CSV [N_PARTICLES=100] [SETTLE_TIME_S=0.05] "
                     "[SINTER_TIME_S=20 pulse durations] [SPOT_RADIUS_IN_R=2]" << std::endl;
        return 2;
    }
    const sintercal::Parameters parameters(argv[1], static_cast<unsigned>(std::stoul(argv[2])));
    const unsigned n = argc > 4 ? static_cast<unsigned>(std::stoul(argv[4])) : 100u;
    const double settle = argc > 5 ? std::stod(argv[5]) : 0.05;
    const double sinter = argc > 6 ? std::stod(argv[6]) : 20.0 * parameters("pulseDuration");
    const double spot = argc > 7 ? std::stod(argv[7]) : 2.0;
    SintercalBed bed(parameters, argv[3], n, settle, sinter, spot);
    const auto start = std::chrono::steady_clock::now();
    bed.solve();
    const std::chrono::duration<double> wall = std::chrono::steady_clock::now() - start;
    std::cout << "SintercalBed: " << n << " particles, " << bed.getNumberOfTimeSteps() << " steps of "
              << bed.getTimeStep() << " s, wall " << wall.count() << " s" << std::endl;
    return 0;
}
