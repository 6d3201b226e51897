"""The paper's reported numbers, for the comparisons on the results page."""

from __future__ import annotations

__all__ = ["MEDIAN_ZETA_CM", "SAND_D", "SAND_TABLE1"]

#: The paper's medians of the sensing range ζ per material, cm (Fig. 7(a)).
MEDIAN_ZETA_CM = {"sand": 4.2, "cat_litter": 4.5, "cassia_seed": 2.7, "soybean": 1.3}
#: The paper's calibration of sand, D = {MV*, T*, z̄}.
SAND_D = {"speed_fraction": 0.2, "period_samples": 439, "threshold": 3.9}
#: The paper's Table 1 (sand): MV_i → (RMSE of the z-scores, max z).
SAND_TABLE1 = {
    0.2: (0.9191, 3.9),
    0.3: (1.3739, 7.0),
    0.4: (1.4695, 8.7),
    0.5: (1.2284, 4.2),
    0.6: (1.9801, 12.4),
    0.7: (1.2498, 4.3),
}
