// The calibrated SinterLin species and the run settings shared by the sintercal drivers.
#ifndef SINTERCAL_SPECIES_H
#define SINTERCAL_SPECIES_H

#include "DPMBase.h"
#include "Species/ThermalSinterLinFrictionReversibleAdhesiveSpecies.h"
#include "SintercalParameters.h"

namespace sintercal {

using SinterSpecies = ThermalSinterLinFrictionReversibleAdhesiveSpecies;

/// No MercuryDPM output files (the drivers write their own CSV); a 3D system.
inline void quietSetup(DPMBase& dpm, const std::string& name) {
    dpm.setName(name);
    dpm.dataFile.setFileType(FileType::NO_FILE);
    dpm.restartFile.setFileType(FileType::NO_FILE);
    dpm.fStatFile.setFileType(FileType::NO_FILE);
    dpm.eneFile.setFileType(FileType::NO_FILE);
    dpm.setParticlesWriteVTK(false);
    dpm.setSystemDimensions(3);
    dpm.setParticleDimensions(3);
}

/// The run's calibrated contact: stiffnesses, plasticity depth, damping and sinter type and rate.
inline void setCalibratedContact(SinterSpecies& s, const Parameters& p) {
    s.setLoadingStiffness(p("loadingStiffness"));
    s.setUnloadingStiffnessMax(p("unloadingStiffnessMax"));
    s.setCohesionStiffness(p("cohesionStiffness"));
    s.setPenetrationDepthMax(p("penetrationDepthMax"));
    s.setDissipation(p("dissipation"));
    s.setSinterRate(p("sinterRate"));
    s.setSinterType(p.text("sinterType") == "FRENKEL" ? SINTER_APPROACH::FRENKEL : SINTER_APPROACH::VISCOELASTIC_CONTACT);
}

/// The run's calibrated species; MercuryDPM's own conduction off (the drivers say where heat flows).
inline SinterSpecies calibratedSpecies(const Parameters& p) {
    SinterSpecies s;
    s.setDensity(p("density"));
    setCalibratedContact(s, p);
    s.setSinterAdhesion(p("sinterAdhesion"));
    s.setComplianceZero(p("complianceZero"));
    s.setSurfTension(p("surfTension"));
    s.setFluidity(p("fluidity"));
    s.setSeparationDis(p("separationDis"));
    s.setHeatCapacity(p("heatCapacity"));
    s.setThermalConductivity(0.0);
    return s;
}

} // namespace sintercal

#endif
