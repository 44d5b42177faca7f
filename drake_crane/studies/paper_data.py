"""The paper's measured results, for side-by-side tables.

Koivumaki & Mattila, "An Energy-Efficient High Performance Motion Control of a
Hydraulic Crane Applying Virtual Decomposition Control", Sec. VII: Table II
(tracking indicator ``|dx_max| / |v_max|`` in s) and Table III (eq. 33 energy in
kJ), measured on the real HIAB XS 031 over the rectangle path with
point-to-point times ``t_f`` = 2.5, 5 and 10 s. Keys: valve (this package's
names), then ``t_f``; values: ``(cylinder 1, cylinder 2)``.
"""

T_F = (2.5, 5.0, 10.0)

# Table II, "Comparison of controller performances".
INDICATOR_S = {
    "four_way": {2.5: (0.0037, 0.0049), 5.0: (0.0047, 0.0062), 10.0: (0.0098, 0.0088)},
    "smimo": {2.5: (0.0060, 0.0131), 5.0: (0.0055, 0.0129), 10.0: (0.0114, 0.0251)},
}

# Table III, "Comparison of energy usage".
ENERGY_KJ = {
    "four_way": {2.5: (30.0, 30.2), 5.0: (28.8, 27.6), 10.0: (28.0, 26.7)},
    "smimo": {2.5: (21.4, 13.9), 5.0: (20.0, 12.3), 10.0: (19.4, 12.2)},
}

# Sec. VII text: "approximately 30 %" (cylinder 1), "55 %" (cylinder 2) and "42 %" (total)
# less energy with SMIMO.
SAVING_PERCENT = {"cylinder 1": 30.0, "cylinder 2": 55.0, "total": 42.0}


def saving_percent(four_way_kJ: float, smimo_kJ: float) -> float:
    """SMIMO's saving over 4-way, in percent of the 4-way energy."""
    return 100.0 * (1.0 - smimo_kJ / four_way_kJ)
