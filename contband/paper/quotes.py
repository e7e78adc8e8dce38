"""Every number [KL09] quotes, as data: what it is, where it stands, and under what conditions.

The same list drives ``contband reproduce``: each :class:`Quote` names the result key
(:attr:`Quote.key`) that the reproduction fills in, and the report puts the paper's value
beside ours with the difference and a one-line explanation.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Quote:
    """One number quoted by [KL09].

    Attributes
    ----------
    key
        Name of the reproduced value in the results (``results[key]``).
    where
        Place in the paper (section, figure or table).
    quantity
        What the number is, in the paper's words where possible.
    value
        The paper's value (``None`` for a qualitative statement).
    unit
        Unit, ``"-"`` for non-dimensional values, ``"ratio"`` for ratios of times
        (compared as a factor, like times).
    conditions
        The conditions the paper states for it.
    """

    key: str
    where: str
    quantity: str
    value: float | None
    unit: str = "-"
    conditions: str = ""


#: The quoted numbers of [KL09], in the order of the paper.
QUOTES: tuple[Quote, ...] = (
    Quote("pramila_ratio", "§1", "critical speeds and natural frequencies measured in air, "
          "as a fraction of in-vacuum predictions (Pramila's experiments)", None, "-",
          "15-30 %"),
    Quote("fig2_F0_air", "Fig. 2 / §4.3", "fundamental F in air at V = 0, 'about one fifth' "
          "of the vacuum value 1 (its value is the Fig. 7 limit, 0.221)", 0.221, "-",
          "linear, V = 0"),
    Quote("n_fluid", "§4.2", "fluid degrees of freedom", 2860, "DOFs", "Table 1 model"),
    Quote("n_structure", "§4.2", "structure degrees of freedom", 22, "DOFs", "12 elements"),
    Quote("n_unknowns", "§4.2", "unknowns of the fully coupled HB problem", 48994, "-",
          "H = 8"),
    Quote("t_full", "Table 1", "cpu time, full coupled model", 86873, "s",
          "curve AB, Matlab R2007b on 16 cores of 2.4 GHz Xeon E7330"),
    Quote("t_decomposed", "Table 1", "cpu time, decomposed model", 862, "s", "curve AB"),
    Quote("t_modal", "Table 1", "cpu time, decomposed and mode superposed (periodic solution)",
          84, "s", "curve AB, modal analysis excluded"),
    Quote("t_modal_analysis", "Table 1", "cpu time of the fluid modal analysis", 294, "s", ""),
    Quote("speedup_decomposed", "§4.2", "decomposition reduces the cpu time to", 0.01, "ratio",
          "'one hundredth' of the full model"),
    Quote("speedup_modal", "§4.2", "modal superposition reduces the cpu time to", 0.001, "ratio",
          "'one thousandth' of the full model"),
    Quote("fig4_max_error", "Fig. 4 / §4.2", "largest frequency difference of the decomposed "
          "and modal models from the full model, with boundary damping", 1.0, "%",
          "curve AB, 'less than one percent'"),
    Quote("fig4_error_no_radiation", "Fig. 4 / §4.2", "the same without boundary damping",
          0.0, "%", "'almost no difference'"),
    Quote("fig5_all_modes", "Fig. 5 / §4.2", "accuracy demands the use of all the fluid "
          "eigenmodes", None, "-", "modal superposition, truncated mode sets"),
    Quote("harmonics_range", "§4.3", "number of harmonics chosen by eps2 = 0.1", None, "-",
          "between 4 and 32"),
    Quote("fig6_air_over_vacuum", "Fig. 6 / §4.3", "air reduces the subcritical frequencies "
          "to about (the ratio air / vacuum; 0.221 at V = 0)", 0.221, "-",
          "'about one fifth', V < 1"),
    Quote("F_air_V103_A0", "§4.3", "linear-limit frequency in air", 0.17, "-",
          "A/L = 0, V = 1.03"),
    Quote("F_vac_V105_A0", "§4.3", "linear-limit frequency in vacuum", 0.1, "-",
          "A/L = 0, V = 1.05"),
    Quote("F_air_V14_A001", "§4.3", "free-vibration frequency in air", 0.127, "-",
          "A/L = 0.01, V = 1.4"),
    Quote("F_vac_V14_A001", "§4.3", "free-vibration frequency in vacuum", 0.51, "-",
          "A/L = 0.01, V = 1.4"),
    Quote("fig7_limit_F", "Fig. 7 / §4.3", "frequency beyond which the lower amplitude ranges "
          "are not obtainable", 0.221, "-", "band in air"),
    Quote("fig8_critical_speed", "Fig. 8 / §4.3", "the critical velocity increases slightly "
          "through air and geometric nonlinearity", None, "-", ""),
    Quote("fig9_phase", "Fig. 9 / §4.3", "the spatial phase of the first mode shifts more as "
          "the transport velocity increases", None, "-",
          "V = 0, 0.60, 0.99 (A/L = 0.01 and about 0), V = 1.40 (A/L = 0.01 and 0.0078)"),
)


def quote(key: str) -> Quote:
    """The quote called ``key``."""
    for q in QUOTES:
        if q.key == key:
            return q
    raise KeyError(key)
