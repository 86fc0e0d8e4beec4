"""The sun: where it stands at a place and a time, and the light that reaches the ground (pure).

:func:`solar_position` is NOAA's solar calculator (the low-precision ephemeris of Meeus,
*Astronomical Algorithms*, ch. 25, with the equation of time), good to about 0.01° for the
years 1800-2100, with the atmosphere's refraction near the horizon (NOAA's piecewise fit). The
world's azimuth is measured from +x_W towards +y_W; x_W points north (README "Conventions"),
so y_W points west and the world azimuth is minus the compass bearing (clockwise from north).

:func:`sun_lamp` is the direct sunlight on a surface facing the sun: with ``sun_colour:
white`` the configured ``sun_strength_W_m2``, white; with ``air_mass`` that strength is the
zenith sun's and the light crosses ``m`` air masses (Kasten & Young 1989) of a clear sky,
Rayleigh scattering (optical depth 0.008735 λ^-4.08, λ in µm: Leckner 1978) plus a rural
aerosol (Ångström β = 0.06, α = 1.3), at the R, G, B wavelengths 0.61, 0.55 and 0.465 µm: a low
sun is weaker and warmer (at 55° elevation 0.95 of the zenith's luminance; at 10°, 0.36 and
R/B 2.3 × the zenith's; at 5°, 0.13 and 5.4 ×). Its colour is normalised to a Rec. 709
luminance of 1, its strength is the luminance.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from datetime import UTC, datetime, timedelta

import numpy as np

#: Rec. 709 luminance weights (linear RGB)
LUMINANCE_RGB = (0.2126, 0.7152, 0.0722)
#: the wavelengths standing for the R, G and B channels [µm]
WAVELENGTHS_UM = (0.61, 0.55, 0.465)
#: a clear rural sky's aerosol: Ångström turbidity β and exponent α
ANGSTROM_BETA, ANGSTROM_ALPHA = 0.06, 1.3


@dataclass(frozen=True)
class SolarPosition:
    """The sun seen from a site: elevation above the horizon (refracted) and compass bearing."""

    elevation_deg: float  # above the horizon, with refraction [deg]
    bearing_deg: float  # clockwise from true north [deg], 0-360

    @property
    def world_azimuth_deg(self) -> float:
        """The azimuth in W (from +x_W = north towards +y_W = west) [deg], -180..180."""
        return float((-self.bearing_deg + 180.0) % 360.0 - 180.0)


def parse_local_time(date: str, local_time: str, utc_offset_h: float) -> datetime:
    """The UTC instant of ``date`` (YYYY-MM-DD) at ``local_time`` (HH:MM or HH:MM:SS) in a zone
    ``utc_offset_h`` hours east of UTC (ValueError if either does not parse)."""
    fmt = "%Y-%m-%d %H:%M:%S" if local_time.count(":") == 2 else "%Y-%m-%d %H:%M"
    local = datetime.strptime(f"{date} {local_time}", fmt)
    return (local - timedelta(hours=utc_offset_h)).replace(tzinfo=UTC)


def solar_position(latitude_deg: float, longitude_deg: float, when_utc: datetime) -> SolarPosition:
    """The sun's position at latitude/longitude (north, east positive) [deg] at ``when_utc``."""
    jd = when_utc.timestamp() / 86400.0 + 2440587.5  # Julian day
    T = (jd - 2451545.0) / 36525.0  # Julian centuries since J2000.0
    L0 = (280.46646 + T * (36000.76983 + 0.0003032 * T)) % 360.0  # geometric mean longitude
    M = 357.52911 + T * (35999.05029 - 0.0001537 * T)  # mean anomaly
    e = 0.016708634 - T * (0.000042037 + 0.0000001267 * T)  # orbit eccentricity
    Mr = math.radians(M)
    C = (math.sin(Mr) * (1.914602 - T * (0.004817 + 0.000014 * T))
         + math.sin(2 * Mr) * (0.019993 - 0.000101 * T) + math.sin(3 * Mr) * 0.000289)  # fmt: skip
    omega = 125.04 - 1934.136 * T
    apparent = L0 + C - 0.00569 - 0.00478 * math.sin(math.radians(omega))
    eps0 = 23.0 + (26.0 + (21.448 - T * (46.815 + T * (0.00059 - T * 0.001813))) / 60.0) / 60.0
    eps = math.radians(eps0 + 0.00256 * math.cos(math.radians(omega)))  # obliquity, corrected
    lam = math.radians(apparent)
    decl = math.asin(math.sin(eps) * math.sin(lam))
    y = math.tan(eps / 2.0) ** 2
    L0r = math.radians(L0)
    eq_time_min = 4.0 * math.degrees(
        y * math.sin(2 * L0r) - 2 * e * math.sin(Mr) + 4 * e * y * math.sin(Mr) * math.cos(2 * L0r)
        - 0.5 * y * y * math.sin(4 * L0r) - 1.25 * e * e * math.sin(2 * Mr)
    )  # fmt: skip
    minutes = when_utc.hour * 60.0 + when_utc.minute + when_utc.second / 60.0
    true_solar_min = (minutes + eq_time_min + 4.0 * longitude_deg) % 1440.0
    hour_angle = math.radians(true_solar_min / 4.0 - 180.0)
    lat = math.radians(latitude_deg)
    cos_zenith = (math.sin(lat) * math.sin(decl)
                  + math.cos(lat) * math.cos(decl) * math.cos(hour_angle))  # fmt: skip
    zenith = math.acos(max(-1.0, min(1.0, cos_zenith)))
    elevation = 90.0 - math.degrees(zenith)
    # the bearing from north, clockwise (NOAA's form, by atan2: no quadrant cases)
    bearing = math.degrees(math.atan2(
        math.sin(hour_angle),
        math.cos(hour_angle) * math.sin(lat) - math.tan(decl) * math.cos(lat),
    )) + 180.0  # fmt: skip
    return SolarPosition(elevation + refraction_deg(elevation), bearing % 360.0)


def refraction_deg(elevation_deg: float) -> float:
    """The atmosphere's refraction [deg] at true elevation ``elevation_deg`` (NOAA's fit)."""
    e = elevation_deg
    if e > 85.0:
        return 0.0
    t = math.tan(math.radians(e))
    if e > 5.0:
        arcsec = 58.1 / t - 0.07 / t**3 + 0.000086 / t**5
    elif e > -0.575:
        arcsec = 1735.0 + e * (-518.2 + e * (103.4 + e * (-12.79 + e * 0.711)))
    else:
        arcsec = -20.772 / t
    return arcsec / 3600.0


def air_mass(elevation_deg: float) -> float:
    """Relative optical air mass at (apparent) elevation ``elevation_deg`` (Kasten & Young 1989)."""
    e = max(elevation_deg, 0.0)
    return 1.0 / (math.sin(math.radians(e)) + 0.50572 * (e + 6.07995) ** -1.6364)


def clear_sky_transmittance_rgb(m: float) -> np.ndarray:
    """Direct-beam transmittance (3,) of ``m`` air masses at the R, G, B wavelengths."""
    lam = np.asarray(WAVELENGTHS_UM)
    tau = 0.008735 * lam**-4.08 + ANGSTROM_BETA * lam**-ANGSTROM_ALPHA
    return np.asarray(np.exp(-tau * m))


def sun_lamp(strength_W_m2: float, elevation_deg: float,
             colour: str) -> tuple[float, tuple[float, float, float]]:  # fmt: skip
    """(strength [W m^-2], linear RGB colour of luminance 1) of the sun lamp (module docstring)."""
    if colour == "white":
        return strength_W_m2, (1.0, 1.0, 1.0)
    t = clear_sky_transmittance_rgb(air_mass(elevation_deg)) / clear_sky_transmittance_rgb(1.0)
    luminance = float(np.dot(LUMINANCE_RGB, t))
    rgb = t / luminance
    return strength_W_m2 * luminance, (float(rgb[0]), float(rgb[1]), float(rgb[2]))
