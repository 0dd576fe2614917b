// Reader of a sintercal parameter file ("key value..." lines, '#' comments, SI units, kelvin).
// Written by `sintercal export mercurydpm`; see the README beside it and docs/export.md.
#ifndef SINTERCAL_PARAMETERS_H
#define SINTERCAL_PARAMETERS_H

#include <cstdlib>
#include <fstream>
#include <iostream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

namespace sintercal {

/// One run's values: the shared scalars, the tables, and the row of the chosen run.
class Parameters {
public:
    Parameters(const std::string& file, unsigned run) : file_(file) {
        std::ifstream in(file);
        if (!in) fail("cannot open the file");
        std::string line;
        std::vector<std::string> columns;
        std::map<unsigned, std::vector<double>> rows;
        while (std::getline(in, line)) {
            const auto hash = line.find('#');
            if (hash != std::string::npos) line.erase(hash);
            std::istringstream words(line);
            std::string key;
            if (!(words >> key)) continue;
            if (key == "columns") {
                unsigned n = 0;
                words >> n;
                columns.resize(n);
                for (auto& c : columns) words >> c;
            } else if (key == "run") {
                unsigned i = 0;
                words >> i;
                std::vector<double> row(columns.size());
                for (auto& v : row) if (!(words >> v)) fail("run " + std::to_string(i) + " is short");
                rows[i] = row;
            } else if (key == "absorptionParticle1" || key == "absorptionParticle2" || key == "outputSteps") {
                unsigned n = 0;
                words >> n;
                std::vector<double> values(n);
                for (auto& v : values) if (!(words >> v)) fail(key + " is short");
                arrays_[key] = values;
            } else {
                std::string value;
                words >> value;
                text_[key] = value;
            }
        }
        if (text("format") != "sintercal-mercurydpm") fail("not a sintercal-mercurydpm parameter file");
        const auto found = rows.find(run);
        if (found == rows.end())
            fail("no run " + std::to_string(run) + " (the file has " + text("runs") + " runs: 0 .. runs-1)");
        for (unsigned k = 0; k < columns.size(); ++k) run_[columns[k]] = found->second[k];
    }

    /// A shared scalar or a value of the chosen run.
    double operator()(const std::string& key) const {
        const auto r = run_.find(key);
        if (r != run_.end()) return r->second;
        char* end = nullptr;
        const std::string& t = text(key);
        const double v = std::strtod(t.c_str(), &end);
        if (end == t.c_str()) fail("key '" + key + "' is not a number: " + t);
        return v;
    }

    const std::string& text(const std::string& key) const {
        const auto t = text_.find(key);
        if (t == text_.end()) fail("missing key '" + key + "'");
        return t->second;
    }

    const std::vector<double>& array(const std::string& key) const {
        const auto a = arrays_.find(key);
        if (a == arrays_.end()) fail("missing array '" + key + "'");
        return a->second;
    }

    [[noreturn]] void fail(const std::string& what) const {
        std::cerr << file_ << ": " << what << std::endl;
        std::exit(2);
    }

private:
    std::string file_;
    std::map<std::string, std::string> text_;
    std::map<std::string, std::vector<double>> arrays_;
    std::map<std::string, double> run_;
};

/// Linear interpolation of a table on r = start + k*step, clamped at its ends.
inline double interpolate(const std::vector<double>& table, double start, double step, double r) {
    const double s = (r - start) / step;
    const auto n = table.size();
    if (s <= 0.0) return table.front();
    if (s >= double(n - 1)) return table.back();
    const auto k = static_cast<std::size_t>(s);
    const double w = s - double(k);
    return table[k] + w * (table[k + 1] - table[k]);
}

/// (1 - exp(-z)) / z, with its Taylor series for small z (exponential Euler of a relaxation).
inline double relaxationFactor(double z) {
    if (z < 1e-2) return 1.0 - z * (0.5 - z * (1.0 / 6.0 - z * (1.0 / 24.0 - z * (1.0 / 120.0))));
    return -std::expm1(-z) / z;
}

/// k1(T) = k1/2 [1 + tanh((T_melt - T)/T_var)]; T_var <= 0: no softening.
inline double softenedStiffness(double k1, double temperature, double tMelt, double tVar) {
    if (tVar <= 0.0) return k1;
    return 0.5 * k1 * (1.0 + std::tanh((tMelt - temperature) / tVar));
}

constexpr double stefanBoltzmann = 5.670374419e-8; // W/(m^2 K^4)

} // namespace sintercal

#endif
