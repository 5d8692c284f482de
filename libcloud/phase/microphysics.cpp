// libcloud/phase/microphysics.cpp - the Kessler settings from the parameter table.
#include "libcloud/phase/microphysics.h"

#include "libcloud/core/error.h"
#include "libcloud/core/params.h"

namespace cloud {

KesslerParams kesslerFromParams(const ParamSet& p) {
    KesslerParams k;
    k.on = p.getBool("microphysics.kessler");
    k.surfacePressure = float(p.getFloat("microphysics.surface_pressure"));
    k.surfaceTemperature = float(p.getFloat("microphysics.surface_temperature"));
    k.lapseRate = float(p.getFloat("microphysics.lapse_rate"));
    k.altitude = float(p.getFloat("microphysics.altitude"));
    k.heightScale = float(p.getFloat("microphysics.height_scale"));
    k.latentHeat = float(p.getFloat("microphysics.latent_heat"));
    k.evaporationRate = float(p.getFloat("microphysics.evaporation_rate"));
    k.waterUnit = float(p.getFloat("microphysics.water_unit"));
    k.ambientHumidity = float(p.getFloat("microphysics.ambient_humidity"));
    k.buoyancy = float(p.getFloat("microphysics.buoyancy"));
    k.thetaOffset = float(p.getFloat("microphysics.theta_offset"));
    if (k.on && k.surfaceTemperature - k.lapseRate * k.altitude < 150.f)
        CLOUD_THROW(ValueError, "microphysics.surface_temperature, lapse_rate and altitude give "
                                    << k.surfaceTemperature - k.lapseRate * k.altitude
                                    << " K at the scene's y = 0 (below 150 K, outside Eq 5's range)");
    return k;
}

}  // namespace cloud
