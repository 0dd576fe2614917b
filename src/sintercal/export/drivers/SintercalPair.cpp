// SintercalPair: one sintering particle pair with the calibrated SinterLin species, laser heating,
// convection, radiation, neck conduction, thermal expansion and softening (sintercal export).
//
//   ./SintercalPair parameters.txt RUN out.csv
//
// RUN 0 is the posterior median, RUN k >= 1 the k-th posterior draw. out.csv gets one row per entry
// of the file's outputSteps: the state after that many completed steps. SI units, kelvin.
//
// The mechanics are MercuryDPM's own: velocity Verlet, the kernel's SinterLin force and explicit
// plastic-overlap update (VISCOELASTIC_CONTACT). The heat balance is done here, after the forces of
// each step, as sintercal's engine does it (docs/model.md section 4): exponential Euler per particle
// with convection, linearised radiation and neck conduction, the absorbed laser power
// G (E_in/t_L) e_i(delta/(R1+R2)) over the part of the step inside the pulse, then the radii
// R_i = R0 (1 + alpha (T_i - T_chamber)) and k1 softened at the mean temperature. Expansion moves
// the two centres towards each other by the radius increase instead of growing the radii: the
// overlap is the same, the mass is conserved, and the kernel's sinter laws keep R0 (as the engine's).
#include <chrono>
#include <cmath>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <set>
#include <string>

#include "Mercury3D.h"
#include "Particles/ThermalParticle.h"
#include "SintercalSpecies.h"

using sintercal::SinterSpecies;

class SintercalPair : public Mercury3D {
public:
    SintercalPair(const sintercal::Parameters& p, const std::string& out) : p_(p), out_(out) {
        sintercal::quietSetup(*this, "SintercalPair");
        setGravity(Vec3D(0.0, 0.0, 0.0));
        r0_ = p("radius");
        setDomain(Vec3D(-3.0 * r0_, -2.0 * r0_, -2.0 * r0_), Vec3D(3.0 * r0_, 2.0 * r0_, 2.0 * r0_));
        // neck conduction is part of the heat step below (the kernel's stays off)
        species_ = speciesHandler.copyAndAddObject(sintercal::calibratedSpecies(p));

        k1_ = p("loadingStiffness");
        heat_ = p("heat") > 0.5;
        dt_ = p("timeStep");
        nSteps_ = static_cast<unsigned>(p("numberOfTimeSteps"));
        setTimeStep(dt_);
        setTimeMax(2.0 * p("endTime") + 2.0 * dt_); // the step count ends the run (continueSolve)
        setSaveCount(nSteps_ + 10);
        for (double s : p.array("outputSteps")) outputSteps_.insert(static_cast<unsigned>(s));
        tChamber_ = p("chamberTemperature");
        t1_ = t2_ = tChamber_;
        rad1_ = rad2_ = r0_;
        mcp_ = p("mass") * p("heatCapacity");
        laserPower_ = p("laserGain") * p("laserEnergy") / p("pulseDuration");
    }

    void setupInitialConditions() override {
        // centres at -/+ (2 R0 - delta_0)/2 on the x axis, at rest, at the chamber temperature
        const double x = 0.5 * (2.0 * r0_ - p_("initialOverlap"));
        ThermalParticle q;
        q.setSpecies(species_);
        q.setRadius(r0_);
        q.setTemperature(tChamber_);
        q.setPosition(Vec3D(-x, 0.0, 0.0));
        a_ = particleHandler.copyAndAddObject(q);
        q.setPosition(Vec3D(x, 0.0, 0.0));
        b_ = particleHandler.copyAndAddObject(q);
        csv_.open(out_);
        if (!csv_) p_.fail("cannot write " + out_);
        csv_ << "step,time_s,neck_ratio,temperature_p1_K,temperature_p2_K,overlap_m,plastic_overlap_m\n";
        csv_ << std::setprecision(17);
    }

    void actionsBeforeTimeLoop() override {
        // the contact exists before the first force evaluation, with the relaxed initial plastic
        // overlap (MercuryDPM would start it at 0): same order of arguments as the kernel's lookup
        auto* c = dynamic_cast<SinterLinInteraction*>(interactionHandler.getInteraction(a_, b_, 0));
        if (c == nullptr) p_.fail("the species has no SinterLin interaction");
        c->setPlasticOverlap(p_("initialPlasticOverlap"));
    }

    bool continueSolve() const override { return getNumberOfTimeSteps() < nSteps_; }

    void actionsBeforeTimeStep() override {
        if (getNumberOfTimeSteps() == 0) write(0); // the state after the initial force evaluation
    }

    void actionsAfterTimeStep() override {
        const unsigned step = getNumberOfTimeSteps() + 1; // counted up after this hook
        if (heat_) heatStep(step);
        write(step);
    }

private:
    /// The pair's contact (MercuryDPM erases it once the particles separate).
    const SinterLinInteraction* contact() const {
        if (interactionHandler.getNumberOfObjects() == 0) return nullptr;
        return dynamic_cast<const SinterLinInteraction*>(interactionHandler.getObject(0));
    }

    double overlap() const {
        const auto* c = contact();
        return c != nullptr && c->getOverlap() > 0.0 ? c->getOverlap() : 0.0;
    }

    void heatStep(unsigned step) {
        using sintercal::stefanBoltzmann;
        const double delta = overlap();
        const double gap = rad1_ + rad2_ - delta; // the true centre distance (expansion is a shift)
        const double t0 = (step - 1) * dt_;
        const double start = p_("pulseStart"), stop = start + p_("pulseDuration");
        const double on = std::max(0.0, std::min(t0 + dt_, stop) - std::max(t0, start));
        double in1 = 0.0, in2 = 0.0;
        if (on > 0.0) {
            const double r = delta / (rad1_ + rad2_);
            const double r0 = p_("absorptionStart"), dr = p_("absorptionStep");
            in1 = laserPower_ * sintercal::interpolate(p_.array("absorptionParticle1"), r0, dr, r) * on;
            in2 = laserPower_ * sintercal::interpolate(p_.array("absorptionParticle2"), r0, dr, r) * on;
        }
        const double h = p_("convection"), eps = p_("emissivity");
        const double a1 = 4.0 * constants::pi * rad1_ * rad1_, a2 = 4.0 * constants::pi * rad2_ * rad2_;
        const double env4 = tChamber_ * tChamber_ * tChamber_ * tChamber_;
        const double qc1 = h * a1 * (tChamber_ - t1_), qc2 = h * a2 * (tChamber_ - t2_);
        const double qr1 = eps * stefanBoltzmann * a1 * (env4 - t1_ * t1_ * t1_ * t1_);
        const double qr2 = eps * stefanBoltzmann * a2 * (env4 - t2_ * t2_ * t2_ * t2_);
        double q12 = 0.0, g = 0.0;
        if (delta > 0.0) {
            const double rStar = rad1_ * rad2_ / (rad1_ + rad2_);
            g = p_("thermalConductivity") * (2.0 * constants::pi * rStar * delta) / gap;
            q12 = g * (t2_ - t1_);
        }
        const double rad = 4.0 * eps * stefanBoltzmann;
        const double phi1 = sintercal::relaxationFactor((h * a1 + rad * a1 * t1_ * t1_ * t1_ + g) * dt_ / mcp_);
        const double phi2 = sintercal::relaxationFactor((h * a2 + rad * a2 * t2_ * t2_ * t2_ + g) * dt_ / mcp_);
        const double phic = 0.5 * (phi1 + phi2);
        t1_ += (((qc1 + qr1) * phi1 + q12 * phic) * dt_ + in1) / mcp_;
        t2_ += (((qc2 + qr2) * phi2 - q12 * phic) * dt_ + in2) / mcp_;
        a_->setTemperature(t1_);
        b_->setTemperature(t2_);
        // expansion: the centres approach by the growth of the two radii, half each (the pair stays
        // symmetric); softening: the species' k1 at the mean temperature (the kernel derives
        // delta* and dk from it at the next force evaluation)
        const double alpha = p_("thermalExpansion");
        const double new1 = r0_ * (1.0 + alpha * (t1_ - tChamber_)), new2 = r0_ * (1.0 + alpha * (t2_ - tChamber_));
        const double shift = 0.5 * ((new1 + new2) - (rad1_ + rad2_));
        a_->setPosition(a_->getPosition() + Vec3D(shift, 0.0, 0.0));
        b_->setPosition(b_->getPosition() - Vec3D(shift, 0.0, 0.0));
        rad1_ = new1;
        rad2_ = new2;
        species_->setLoadingStiffness(sintercal::softenedStiffness(k1_, 0.5 * (t1_ + t2_),
                                                                    p_("meltingTemperature"), p_("softeningRange")));
    }

    void write(unsigned step) {
        if (outputSteps_.count(step) == 0) return;
        const double delta = overlap();
        const double neck = delta > 0.0 ? std::sqrt(delta / (0.5 * (rad1_ + rad2_))) : 0.0;
        csv_ << step << ',' << step * dt_ << ',' << neck << ',' << t1_ << ',' << t2_ << ',' << delta << ','
             << (contact() != nullptr ? contact()->getPlasticOverlap() : 0.0) << '\n';
    }

    const sintercal::Parameters& p_;
    std::string out_;
    std::ofstream csv_;
    SinterSpecies* species_ = nullptr;
    ThermalParticle* a_ = nullptr;
    ThermalParticle* b_ = nullptr;
    std::set<unsigned> outputSteps_;
    bool heat_ = false;
    unsigned nSteps_ = 0;
    double r0_ = 0.0, k1_ = 0.0, dt_ = 0.0, tChamber_ = 0.0, t1_ = 0.0, t2_ = 0.0, rad1_ = 0.0, rad2_ = 0.0;
    double mcp_ = 0.0, laserPower_ = 0.0;
};

int main(int argc, char* argv[]) {
    if (argc != 4) {
        std::cerr << "usage: " << argv[0] << " PARAMETER_FILE RUN OUT_CSV  (RUN 0: posterior median, k: draw k)"
                  << std::endl;
        return 2;
    }
    const sintercal::Parameters parameters(argv[1], static_cast<unsigned>(std::stoul(argv[2])));
    SintercalPair pair(parameters, argv[3]);
    const auto start = std::chrono::steady_clock::now();
    pair.solve();
    const std::chrono::duration<double> wall = std::chrono::steady_clock::now() - start;
    std::cout << "SintercalPair: run " << argv[2] << ", " << pair.getNumberOfTimeSteps() << " steps of "
              << pair.getTimeStep() << " s, wall " << wall.count() << " s" << std::endl;
    return 0;
}
