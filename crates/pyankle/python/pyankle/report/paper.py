"""The papers' own numbers, typed from the papers (never computed here), each with its source.

- **Realmuto** — J. Realmuto, G. Klute, S. Devasia, "Nonlinear Passive Cam-Based Springs for
  Powered Ankle Prostheses", J. Med. Devices 9:011007 (2015). Pages are the journal's
  (011007-N).
- **Flynn** — L. Flynn et al., "Ankle-Knee Prosthesis with Active Ankle and Energy Transfer:
  Development of the CYBERLEGs Alpha-Prosthesis" (the preprint's line numbers, "l.").

A value is a float in the unit named in its key, a ``(low, high)`` range, or a string where the
paper states something without a number. ``SOURCES`` gives each key's place in the paper.
"""

from __future__ import annotations

from typing import Dict, Tuple, Union

PaperValue = Union[float, Tuple[float, float], str]

# --- Realmuto --------------------------------------------------------------------------------

#: Table 2 "Comparison of PEA performance in Fig. 7" (p. 011007-5): per row, E⁺/M (J/kg),
#: P⁺/M (W/kg), T_p/M (N·m/kg). Computed by the paper on Palmer 2002 data.
TABLE2: Dict[str, Tuple[float, float, float]] = {
    "Desired": (0.2384, 3.6601, 1.5475),
    "PEA1 w=[0 0 1]": (0.1215, 1.0806, 0.4404),
    "PEA1 w=[1 1 1]": (0.1256, 0.4719, 0.4996),
    "PEA3 w=[0 0 1]": (0.0849, 1.3111, 0.2257),
    "PEA3 w=[1 1 1]": (0.0758, 0.3337, 0.3970),
}

#: Eq. 17 (p. 011007-5): the optimal PEA₃, w = [1 1 1], for M = 85 kg; N·m/radⁱ, i = 0…3.
EQ17_K: Tuple[float, float, float, float] = (41.0, 301.0, 617.0, 439.0)
EQ17_MASS_KG = 85.0

#: Table 3 "Prototype cam design parameters" (p. 011007-6).
TABLE3 = {
    "prime_radius_m": 0.025,
    "roller_radius_m": 0.0095,
    "follower_rate_n_per_m": 817e3,
    "eccentricity_m": 0.00875,
    "c_m2": 1.25e-5,
    "max_pressure_angle_deg": 26.0,
    "min_curvature_mm": 16.0,
}

PAPER: Dict[str, PaperValue] = {
    # §3.3.1 and Fig. 5 (w = [0 0 1]), p. 011007-4/5
    "realmuto.fig5.peak_torque_drop_pea1_to_pea2_pct": 48.4,
    "realmuto.fig5.peak_torque_drop_pea1_to_pea6_pct": 48.8,
    "realmuto.fig5.peak_power_rise_pea1_to_pea2_pct": 23.7,
    # Fig. 8 (p. 011007-5): qualitative only
    "realmuto.fig8.pea3_closer_than_pea1": "PEA₃ (w = [1 1 1]) is closer to the desired ankle stiffness than PEA₁",
    # §3.3.2 and Fig. 9 (p. 011007-5): PEA₃ against PEA₁ (both w = [1 1 1]) and against no PEA
    "realmuto.fig9.pea3_vs_pea1.positive_energy_drop_pct": 40.0,
    "realmuto.fig9.pea3_vs_pea1.peak_power_drop_pct": 29.0,
    "realmuto.fig9.pea3_vs_pea1.peak_torque_drop_pct": 21.0,
    "realmuto.fig9.pea3_vs_none.positive_energy_drop_pct": 68.0,
    "realmuto.fig9.pea3_vs_none.peak_power_drop_pct": 91.0,
    "realmuto.fig9.pea3_vs_none.peak_torque_drop_pct": 74.0,
    # §4.2, Fig. 12 and Table 3 (p. 011007-6/7)
    "realmuto.fig12.max_pressure_angle_limit_deg": 30.0,
    "realmuto.fig12.prototype_max_pressure_angle_deg": TABLE3["max_pressure_angle_deg"],
    # §4.2 and Fig. 13 (p. 011007-7)
    "realmuto.fig13.min_curvature_mm": TABLE3["min_curvature_mm"],
    "realmuto.fig13.min_curvature_limit_mm": 14.25,  # "more than 1.5 times the roller radius R_f = 9.5 mm"
    "realmuto.fig13.functional_range_deg": (-22.0, 20.0),
    # §5.2–5.3, Eqs. 35–39 (p. 011007-8/9)
    "realmuto.shim.measured_rate_n_per_m": 722e3,
    "realmuto.shim.nominal_rate_n_per_m": 817e3,
    "realmuto.shim.shim_mm": 3.0,
    "realmuto.shim.error_nominal_pct": 33.8,
    "realmuto.shim.error_with_shim_pct": 9.9,
    # --- Flynn ----------------------------------------------------------------------------------
    # Fig. 3 caption and l. 150–160
    "flynn.fig3.k130_min_peak_power_w": 111.0,
    "flynn.fig3.k130_best_pretension_mm": 7.0,
    # l. 160 and Fig. 4 caption
    "flynn.fig4.direct_peak_power_w": 304.0,
    "flynn.fig4.maccepa_7mm_peak_power_w": 111.0,
    "flynn.fig4.peak_power_p0_minus_p7_w": 2.0,  # "around 2W"
    "flynn.fig4.phi_range_p0_deg": (-35.0, 10.0),
    "flynn.fig4.phi_range_p7_deg": (-25.0, 2.0),
    "flynn.fig4.peak_phi_velocity_p0_deg_s": 500.0,  # "over 500deg/sec"
    "flynn.fig4.peak_phi_velocity_p7_deg_s": 100.0,  # "below 100deg/sec"
    # §3.1, l. 166–177 and Fig. 6 caption: qualitative
    "flynn.fig6.verdict": "all three motor/gearbox combinations track the torque within Winter's SD, except in swing",
    # §2.2 text on Fig. 9 (l. ~280–285)
    "flynn.fig9.energy_without_et_j": 22.0,
    "flynn.fig9.energy_reduction_j": 7.0,
    "flynn.fig9.energy_reduction_pct": 30.0,
    "flynn.fig9.peak_power_reduction_pct": 25.0,
    "flynn.fig9.peak_cable_force_n": 650.0,  # Fig. 18 text, l. ~465: "should be around 650N when tuned correctly"
    # walking tests with ET (text before Fig. 17) and Fig. 17 caption: qualitative
    "flynn.fig17.wa": "WA locked from heel strike until the CoP passes a threshold",
    "flynn.fig17.et": "ET locks when WA unlocks; released past a knee angle or at toe-off",
}

SOURCES: Dict[str, str] = {
    "realmuto.table2": "Realmuto Table 2, p. 011007-5",
    "realmuto.eq17": "Realmuto Eq. 17, p. 011007-5",
    "realmuto.fig5": "Realmuto §3.3.1 and Fig. 5, p. 011007-4",
    "realmuto.fig8": "Realmuto §3.3.2 and Fig. 8, p. 011007-5",
    "realmuto.fig9": "Realmuto §3.3.2 and Fig. 9, p. 011007-5",
    "realmuto.fig12": "Realmuto §4.2, Fig. 12 and Table 3, p. 011007-6/7",
    "realmuto.fig13": "Realmuto §4.2, Fig. 13 and Table 3, p. 011007-6/7",
    "realmuto.shim": "Realmuto §5.2–5.3, Eqs. 35–39, Fig. 16, p. 011007-8/9",
    "flynn.fig3": "Flynn Fig. 3 caption, l. 150–160",
    "flynn.fig4": "Flynn l. 160 and Fig. 4 caption",
    "flynn.claim": "Flynn l. 160 (\"reduced from the 304W … to around 111W\") and Fig. 4 caption",
    "flynn.fig6": "Flynn §3.1, l. 166–177 and Fig. 6 caption",
    "flynn.fig9": "Flynn §2.2 text on Fig. 9 (l. ~280–285) and Fig. 9 caption",
    "flynn.fig17": "Flynn walking tests with the energy transfer (text before Fig. 17) and Fig. 17 caption",
}
