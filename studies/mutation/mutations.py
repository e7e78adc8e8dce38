"""The planted bugs of the mutation check (``run.py``): one plausible slip per entry.

Each entry names the file, an exact text of it (it must occur once), the mutated text,
why the slip is plausible, and the tests to run, cheapest and most specific first (the
first failure stops the run). An entry with ``harmless`` says why that slip cannot
change any result; it is planted to show that it survives for that reason only. The
first four are the bugs a review found uncaught (issue 19); the others cover the core:
harmonic balance, the tracer and its harmonic control, continuation, stability, the
fluid coupling, the archive and resume.
"""

from __future__ import annotations

from typing import NamedTuple


class Mutation(NamedTuple):
    id: str
    file: str
    original: str
    mutated: str
    why: str
    tests: tuple[str, ...]
    #: Why the slip cannot change a result, for one that survives by design.
    harmless: str = ""


HB = "contband/discretizations/harmonic_balance.py"
HB_JAC = "contband/discretizations/jacobian_assembly.py"
HB_EPS = "contband/discretizations/truncation.py"
TRACER = "contband/analyses/tracer.py"
HCTRL = "contband/analyses/harmonic_control.py"
HRUN = "contband/analyses/control_run.py"
HEST = "contband/analyses/error_estimate.py"
BASE = "contband/continuation/_base.py"  # the stepping loop
CORRECTOR = "contband/continuation/corrector.py"
CHORD = "contband/continuation/chord.py"  # the chord rules
EVENTS = "contband/continuation/events.py"  # events and their location
PALC = "contband/continuation/pseudo_arclength.py"
NATURAL = "contband/continuation/natural.py"
STAB = "contband/analyses/stability.py"
BAND = "contband/systems/fluid/band.py"
WRITER = "contband/io/writer.py"  # the archive writer (io/archive.py until issue 20)
REPLAY = "contband/io/replay.py"  # snapshot + journal
RESUME = "contband/io/resume.py"
LINALG = "contband/_core/linalg.py"
BORDERED = "contband/_core/bordered.py"  # RowUpdate (in linalg.py until 2026-12-24)
LEVELS = "contband/_core/banded.py"
SCHUR = "contband/_core/schur.py"
VERIFY = "contband/analyses/verify.py"
RESON = "contband/analyses/resonance.py"

T_EPS = "tests/test_epsilon2_definition.py"
T_JAC = "tests/test_jacobians.py"
T_DUFF = "tests/test_duffing.py"
T_ACC = "tests/test_accuracy.py"
T_CONT = "tests/test_continuation.py"
T_STAB = "tests/test_stability.py"
T_BSTAB = "tests/test_band_stability.py"
T_HALF = "tests/test_half_model.py"
T_BAND = "tests/test_band.py"
T_FLUID = "tests/test_fluid_solvers.py"
T_KILL = "tests/test_archive_kills.py"
T_ARCH = "tests/test_archive.py"
T_CHAIN = "tests/test_chain.py"
T_EXACT = "tests/test_exact_amplitude.py"
T_FOLD = "tests/test_fold_continuation.py"
T_BIF = "tests/test_string_bifurcations.py"
T_HBDEF = "tests/test_hb_definitions.py"
T_HCTRL = "tests/test_tracer_rules.py"
T_CRULE = "tests/test_continuation_rules.py"
T_HILL = "tests/test_hill_rules.py"
T_SN = "tests/test_structured_newton.py"
T_VER = "tests/test_verify.py"
T_IRES = "tests/test_internal_resonance.py"
T_SBIF = "tests/test_string_bifurcations.py"

MUTATIONS = [
    # -- the four the review found uncaught ------------------------------------------------
    Mutation("eps2-upper-harmonic", HB_EPS,
             "return max(2 * h, h + 2)", "return max(2 * h + 1, h + 2)",
             "ε2 sums the harmonics up to 2H + 1 instead of 2H", (T_EPS, T_DUFF, T_JAC)),
    Mutation("half-model-factor", BAND,
             "-self._sym * S.T", "-S.T",
             "the full formulation drops the half model's symmetry factor 2 on the coupling",
             (T_HALF, T_BAND, T_FLUID)),
    Mutation("archive-apply-after-snapshot", WRITER,
             """            apply(self.state, rec)
            now = time.perf_counter()
            if now - self._last >= max(self.snapshot_interval, 10.0 * self._cost):
                self._snapshot()""",
             """            now = time.perf_counter()
            if now - self._last >= max(self.snapshot_interval, 10.0 * self._cost):
                self._snapshot()
            apply(self.state, rec)""",
             "a record is applied after the snapshot that claims to contain it",
             (T_KILL, T_ARCH)),
    Mutation("resume-one-point-early", RESUME,
             "for i in range(len(pts) - 1, n0 - 1, -1):",
             "for i in range(len(pts) - 2, n0 - 1, -1):",
             "resume restarts from the regular point before the last stored one", (T_KILL,),
             harmless="every stored regular point carries its full restart state (point, "
                      "next step, control state), so restarting one earlier recomputes the "
                      "same points bit for bit (test_archive_kills checks it); it only costs "
                      "one point"),
    Mutation("resume-restart-list", RESUME,
             "ResumeState([record_point(q) for q in pts[:i + 1]]",
             "ResumeState([record_point(q) for q in pts[:i]]",
             "resume continues from the point before the restart point, with its step",
             (T_KILL, T_ARCH)),
    Mutation("resume-next-step", RESUME,
             'ds = p["ds"] if new_segment else cont._next_step(p["ds"], p["iterations"])',
             'ds = p["ds"]',
             "resume takes the restart point's step again instead of the next one",
             (T_KILL, T_ARCH)),
    # -- harmonic balance ------------------------------------------------------------------
    Mutation("hb-derivative-sign", HB,
             "d[2 * k, 2 * k - 1] = -k", "d[2 * k, 2 * k - 1] = k",
             "d/dtau of cos k tau taken as +k sin k tau", (T_JAC, T_DUFF)),
    Mutation("hb-excitation-sine", HB,
             "f[2 * e.harmonic] += e.sin", "f[2 * e.harmonic] -= e.sin",
             "the sine part of a harmonic force enters with the wrong sign",
             (T_HBDEF, T_JAC, T_DUFF, T_CHAIN)),
    Mutation("hb-synthesis-sine", HB,
             "c[1:] = 0.5 * (X[1::2] - 1j * X[2::2])", "c[1:] = 0.5 * (X[1::2] + 1j * X[2::2])",
             "the FFT synthesis (large n_time (2H + 1)) flips the sines", (T_JAC, T_DUFF)),
    Mutation("hb-analysis-sine", HB,
             "out[2::2] = -2.0 * c[1:].imag", "out[2::2] = 2.0 * c[1:].imag",
             "the FFT analysis returns -b_k", (T_JAC, T_DUFF)),
    Mutation("hb-dft-factor", HB,
             "anal[1:] = (2.0 / n_t) * synth[:, 1:].T", "anal[1:] = (1.0 / n_t) * synth[:, 1:].T",
             "the DFT-matrix analysis drops the factor 2 of the cos/sin coefficients",
             (T_JAC, T_DUFF)),
    Mutation("hb-jacobian-table-sign", HB_JAC,
             "b1[sc], b2[sc] = -sgn[sc], -1.0", "b1[sc], b2[sc] = sgn[sc], -1.0",
             "a sign of the product-to-sum table of the sine-cosine blocks", (T_JAC, T_DUFF)),
    Mutation("hb-jacobian-table-ss", HB_JAC,
             "a1[ss], a2[ss] = 1.0, -1.0", "a1[ss], a2[ss] = 1.0, 1.0",
             "sin k sin l = (cos(k-l) - cos(k+l))/2 taken with +", (T_JAC, T_DUFF)),
    Mutation("hb-gyroscopic-epmc-sign", HB_JAC,
             "gyr = k * omega * (C - xi * Me)[None]", "gyr = k * omega * (C + xi * Me)[None]",
             "the dense Jacobian's EPMC term with the wrong sign", (T_JAC, T_DUFF)),
    Mutation("hb-domega-factor", HB,
             "drdw = 2.0 * omega * xm + xc", "drdw = omega * xm + xc",
             "dR/domega of omega^2 M q'' drops the factor 2", (T_JAC, T_DUFF)),
    Mutation("hb-dxi-sign", HB,
             'out["dr_dxi"] = (-omega * xme).ravel()', 'out["dr_dxi"] = (omega * xme).ravel()',
             "dR/dxi with the wrong sign", (T_JAC, T_DUFF)),
    Mutation("hb-epmc-residual-sign", HB,
             "res -= (omega * xi) * xme", "res += (omega * xi) * xme",
             "the EPMC damping -xi M q' added with the wrong sign", (T_JAC, T_DUFF, T_CHAIN)),
    Mutation("hb-sparse-epmc-sign", HB_JAC,
             """            data = vals
            a2, a1, a1x, a0 = plan["lin_data"]
            data[plan["lin"]] += omega**2 * a2 + omega * (a1 - xi * a1x) + a0""",
             """            data = vals
            a2, a1, a1x, a0 = plan["lin_data"]
            data[plan["lin"]] += omega**2 * a2 + omega * (a1 + xi * a1x) + a0""",
             "the sparse fast path's EPMC term with the wrong sign", (T_JAC, T_DUFF)),
    Mutation("hb-sparse-epmc-sign-mostly-nonlinear", HB_JAC,
             """            data[plan["nl_pos"]] = vals
            a2, a1, a1x, a0 = plan["lin_data"]
            data[plan["lin"]] += omega**2 * a2 + omega * (a1 - xi * a1x) + a0""",
             """            data[plan["nl_pos"]] = vals
            a2, a1, a1x, a0 = plan["lin_data"]
            data[plan["lin"]] += omega**2 * a2 + omega * (a1 + xi * a1x) + a0""",
             "the EPMC term with the wrong sign where the pattern is mostly nonlinear",
             (T_JAC, T_DUFF)),
    Mutation("hb-velocity-tangent-sign", HB_JAC,
             "bvd[:, 1::2] = -ll * bv[:, 2::2]", "bvd[:, 1::2] = ll * bv[:, 2::2]",
             "the chain rule through qd = omega D x with the wrong sign", (T_JAC, T_FOLD)),
    Mutation("hb-operator-sine", HB,
             "out[2 * k - 1], out[2 * k] = y.real, -y.imag",
             "out[2 * k - 1], out[2 * k] = y.real, y.imag",
             "a harmonic operator (condensed fluid) returns -b_k", (T_HALF, T_BAND, T_JAC)),
    Mutation("hb-operator-jacobian", HB_JAC,
             "(2 * k, 2 * k - 1, -b)", "(2 * k, 2 * k - 1, b)",
             "the Jacobian block -Im Z of a harmonic operator with the wrong sign",
             (T_HALF, T_BAND, T_JAC)),
    Mutation("hb-min-samples", HB,
             "return (p + 1) * n_harmonics + 1 if", "return p * n_harmonics + 1 if",
             "the alias-free sample count off by H", (T_JAC, T_EPS)),
    Mutation("hb-eps2-factor", HB_EPS,
             "rk = 2.0 * c[j]", "rk = c[j]",
             "ε2 (per-harmonic path) drops the factor 2 of the complex amplitude", (T_EPS,
                                                                                   T_FLUID)),
    Mutation("hb-eps2-damping-sign", HB_EPS,
             "z = K[None] - (k * omega) ** 2 * M[None] + 1j * k * omega * (C - xi * Me)[None]",
             "z = K[None] - (k * omega) ** 2 * M[None] + 1j * k * omega * (C + xi * Me)[None]",
             "ε2 (batched path) with the EPMC damping's sign flipped", (T_EPS, T_DUFF)),
    Mutation("hb-eps2-first-harmonic", HB_EPS,
             "[h + 1: k_max + 1] / n_t", "[h + 2: k_max + 1] / n_t",
             "ε2 skips harmonic H + 1 (off by one)", (T_EPS, T_DUFF)),
    Mutation("hb-pad-rows", HB,
             "        rows = 2 * n_harmonics + 1\n        out = np.zeros((rows, n_dof))",
             "        rows = 2 * n_harmonics\n        out = np.zeros((rows + 1, n_dof))",
             "truncation drops the sine of the last kept harmonic", (T_HBDEF, T_ACC, T_DUFF)),
    # -- the tracer and its harmonic control -------------------------------------------------
    Mutation("tracer-beyond", HCTRL,
             "b = h + max(2, h // 4)", "b = h + max(1, h // 4)",
             "the error is measured with one harmonic more instead of two", (T_ACC, T_DUFF)),
    Mutation("tracer-raise-condition", HRUN,
             "if h < c.h_max and (value > c.tol or ahead):",
             "if h < c.h_max and (value > c.tol and ahead):",
             "H is raised only when the estimate both exceeds tol and grows", (T_ACC, T_DUFF)),
    Mutation("tracer-tolerance-met", HRUN,
             'ok = bool(value <= c.tol) and not (p.data.get("verified_error", 0.0) > c.tol)',
             'ok = bool(value <= c.tol) or not (p.data.get("verified_error", 0.0) > c.tol)',
             "a point counts as within the tolerance when only one check passes",
             (T_HCTRL, T_ACC, T_DUFF)),
    Mutation("tracer-amplitude-change", HEST,
             "amp = abs(da) / a0 if a0 > 0 else 0.0", "amp = abs(da) if a0 > 0 else 0.0",
             "the amplitude error is absolute, not relative", (T_ACC, T_DUFF, T_CHAIN)),
    Mutation("tracer-low-threshold", HRUN,
             "self.below = self.below + 1 if value < c.low * c.tol else 0",
             "self.below = self.below + 1 if value < c.tol else 0",
             "H is lowered as soon as the estimate is below tol (not low * tol)",
             (T_HCTRL, T_ACC, T_DUFF, T_KILL)),
    Mutation("tracer-extrapolation-power", HRUN,
             "guess = e2 * max(1.0, e2 / e1) ** (self.skipped + 1)",
             "guess = e2 * max(1.0, e2 / e1) ** self.skipped",
             "the extrapolated estimate lags one point", (T_ACC, T_KILL, T_DUFF)),
    Mutation("tracer-restore-pairs", HRUN,
             "self.computed = pairs[2 - int(s[5]):]", "self.computed = pairs[int(s[5]):]",
             "a resume restores the wrong estimates of the control", (T_KILL, T_ARCH)),
    Mutation("tracer-snapshot-before-count", TRACER,
             """        run.count(p, prob)
        p.data["_control"] = run.snapshot()""",
             """        p.data["_control"] = run.snapshot()
        run.count(p, prob)""",
             "the control state is stored before the point is counted", (T_KILL, T_ARCH)),
    Mutation("tracer-hyperplane-weights", HEST,
             "    row = t * w * w\n    if cont is not None:",
             "    row = t * w\n    if cont is not None:",
             "the error estimate's hyperplane with the weights once instead of squared",
             (T_HCTRL, T_ACC, T_DUFF)),
    Mutation("tracer-pd-threshold", TRACER,
             "if arg > np.pi - 0.05:", "if arg > np.pi / 2:",
             "a Neimark-Sacker crossing above pi/2 classified as period doubling",
             (T_HCTRL, T_STAB)),
    Mutation("tracer-floquet-epmc", TRACER,
             "            fl = floquet(hb, x, omega, 0.0)",
             "            fl = floquet(hb, x, omega, xi)",
             "a dissipative backbone's stability with the EPMC term kept", (T_BSTAB, T_STAB)),
    Mutation("tracer-resume-ds", TRACER,
             "first = dataclasses.replace(stored, ds=resumed.ds)", "first = stored",
             "the resumed continuer starts with the stored point's step", (T_KILL, T_ARCH)),
    # -- continuation ----------------------------------------------------------------------
    Mutation("cont-fold-event", EVENTS,
             'return Event("LP", lambda p: float(p.tangent[-1]))',
             'return Event("LP", lambda p: float(p.tangent[0]))',
             "the fold test function reads the first component of the tangent",
             (T_CRULE, T_CONT, T_DUFF)),
    Mutation("cont-tangent-orientation", CORRECTOR,
             "        if np.dot(t * w, ref * w) < 0:\n            t = -t\n        return t, lu.det"
             "_sign",
             "        if np.dot(t * w, ref * w) > 0:\n            t = -t\n        return t, lu.det"
             "_sign",
             "the tangent is oriented against the reference", (T_CRULE, T_CONT, T_DUFF)),
    Mutation("cont-newton-unweighted", CORRECTOR,
             "size = float(np.linalg.norm(dz * w))", "size = float(np.linalg.norm(dz))",
             "Newton's convergence test on the unweighted step", (T_CRULE, T_CONT, T_DUFF, T_BAND)),
    Mutation("cont-constraint-sign", CORRECTOR,
             "g = 0.0 if fixed else float(row @ (z - z0))",
             "g = 0.0 if fixed else float(row @ (z0 - z))",
             "the arclength constraint's residual with the wrong sign", (T_CRULE, T_CONT),
             harmless="Newton starts on the hyperplane (z = z0, g = 0) and the constraint is "
                      "linear, so every step keeps g = 0 to rounding: its sign never enters"),
    Mutation("cont-step-growth", BASE,
             "elif iterations > opts.target_iterations + 2:\n            ds *= opts.shrink",
             "elif iterations > opts.target_iterations + 2:\n            ds *= opts.growth",
             "the step grows after a hard corrector", (T_CRULE, T_CONT, T_DUFF, T_ACC)),
    Mutation("cont-illinois-branch", EVENTS,
             "            if np.sign(f) == np.sign(f_lo):\n                lo, f_lo = s, f",
             "            if np.sign(f) != np.sign(f_lo):\n                lo, f_lo = s, f",
             "the location keeps the wrong half of the bracket", (T_CRULE, T_CONT, T_DUFF)),
    Mutation("cont-land-length", BASE,
             "        if length > ds:\n            return None, 0",
             "        if length < ds:\n            return None, 0",
             "a step lands on the parameter bound only when the bound is beyond it",
             (T_EXACT, T_CRULE, T_CONT)),
    Mutation("cont-arclength-s", BASE,
             "                new.s = point.s + ds\n",
             "                new.s = point.s\n",
             "the arclength of a new point is not advanced", (T_CRULE, T_CONT, T_KILL)),
    Mutation("palc-predictor-weight", PALC,
             "row = point.tangent * w * w", "row = point.tangent * w",
             "the corrector hyperplane weighted once", (T_CRULE, T_CONT, T_DUFF)),
    Mutation("natural-step", NATURAL,
             "dlam = np.sign(t[-1]) * ds / w[-1]", "dlam = np.sign(t[-1]) * ds * w[-1]",
             "the natural step multiplies by the parameter weight", (T_CRULE, T_CONT, T_BIF)),
    # -- stability ---------------------------------------------------------------------------
    Mutation("stab-period", STAB,
             "period = 2.0 * np.pi / abs(omega)", "period = np.pi / abs(omega)",
             "the period of the multipliers halved", (T_STAB,)),
    Mutation("stab-gyroscopic-factor", STAB,
             "d1 = 2.0 * omega * np.kron(D, M) + np.kron(np.eye(r), C - xi * Me)",
             "d1 = omega * np.kron(D, M) + np.kron(np.eye(r), C - xi * Me)",
             "Hill's Delta_1 drops the factor 2 of 2 omega D M (dense)", (T_STAB,)),
    Mutation("stab-centroid-sign", STAB,
             "num = (k * (pos - neg)).sum(axis=(0, 1))", "num = (k * (pos + neg)).sum(axis=(0, 1))",
             "the eigenvector centroid adds both harmonic signs", (T_HILL, T_STAB)),
    Mutation("stab-unstable-tolerance", STAB,
             "n_unst = int(np.count_nonzero(np.abs(mu) > 1.0 + tol))",
             "n_unst = int(np.count_nonzero(np.abs(mu) > 1.0 - tol))",
             "multipliers on the unit circle count as unstable", (T_STAB, T_BSTAB)),
    Mutation("stab-trivial-count", STAB,
             "k = 2 if n_trivial is None else int(n_trivial)",
             "k = 1 if n_trivial is None else int(n_trivial)",
             "only one trivial multiplier removed from a backbone point", (T_HILL, T_STAB)),
    Mutation("stab-companion-sign", STAB,
             "a = np.block([[np.zeros((N, N)), np.eye(N)], [-solve(jac), -solve(d1)]])",
             "a = np.block([[np.zeros((N, N)), np.eye(N)], [-solve(jac), solve(d1)]])",
             "the companion matrix with the damping block's sign flipped", (T_STAB,)),
    Mutation("stab-duplicate-shift", STAB,
             "if k != 0 and abs(d - 1j * k * omega) <= 1e-6 * (abs(s) + omega):",
             "if abs(d - 1j * k * omega) <= 1e-6 * (abs(s) + omega):",
             "a repeated exponent (k = 0) is taken as a shifted copy", (T_STAB, T_BSTAB)),
    # -- fluid coupling -------------------------------------------------------------------------
    Mutation("fluid-condensed-symmetry", BAND,
             "g, dg = self._sym * np.asarray(g), self._sym * np.asarray(dg)",
             "g, dg = np.asarray(g), self._sym * np.asarray(dg)",
             "the condensed operator drops the half model's factor 2", (T_HALF, T_BAND)),
    Mutation("fluid-operator-chain", BAND,
             "dz = -self._rho * k * (2.0 * s * g + s * s * dg)",
             "dz = -self._rho * (2.0 * s * g + s * s * dg)",
             "dZ_k/domega drops the chain factor k of s = k omega", (T_BAND, T_HALF)),
    Mutation("fluid-operator-sign", BAND,
             "z = -self._rho * s * s * g", "z = self._rho * s * s * g",
             "the condensed fluid acts as a stiffness instead of an added mass", (T_HALF,
                                                                                T_BAND)),
    Mutation("fluid-modal-derivative", BAND,
             "dgw = -y.T @ (((-2.0 * s) + 1j * np.diag(self._delta))[:, None] * y)",
             "dgw = -y.T @ (((2.0 * s) + 1j * np.diag(self._delta))[:, None] * y)",
             "dG/ds of the modal fluid with the wrong sign of -2s", (T_BAND, T_HALF)),
    Mutation("fluid-full-mass", BAND,
             "[[sp.csr_matrix(ms), None], [self._rho * S, lm]]",
             "[[sp.csr_matrix(ms), None], [S, lm]]",
             "the full formulation's mass block drops the air density", (T_HALF, T_BAND)),
    Mutation("fluid-density-derivative", BAND,
             "return -s * s * self._condensed(s)[0]", "return -s * self._condensed(s)[0]",
             "dZ_k/drho drops a factor s", (T_JAC, T_BAND)),
    # -- archive ---------------------------------------------------------------------------------
    Mutation("archive-drop-journal-first", WRITER,
             "                self._snapshot(final=True)\n                drop_journal(self.path)",
             "                drop_journal(self.path)\n                self._snapshot(final=True)",
             "the journal is deleted before the final snapshot holds its records",
             (T_KILL, T_ARCH)),
    Mutation("archive-rewind-count", WRITER,
             'self._record({"t": "rewind", "b": name, "n": len(state.points)})',
             'self._record({"t": "rewind", "b": name, "n": len(state.points) - 1})',
             "a resume drops the restart point from the archive", (T_KILL, T_ARCH)),
    Mutation("archive-replay-from-start", REPLAY,
             "for _, rec in journal.records(jp, start):",
             "for _, rec in journal.records(jp, 0):",
             "a reader replays the whole journal over the snapshot", (T_KILL, T_ARCH)),
    Mutation("archive-rewind-apply", REPLAY,
             'del br.points[rec["n"]:]', 'del br.points[rec["n"] + 1:]',
             "a rewind keeps one point too many", (T_KILL, T_ARCH)),
    Mutation("archive-offset-before-append", WRITER,
             'self.state.attrs["journal_offset"] = offset',
             'self.state.attrs["journal_offset"] = offset - len(journal.pack(rec))',
             "the snapshot's journal offset stops before the record it holds",
             (T_KILL, T_ARCH)),
    # -- resume ----------------------------------------------------------------------------------
    Mutation("resume-new-segment", RESUME,
             "new_segment = i == n0 or harm[i] != harm[i - 1]", "new_segment = i == n0",
             "a restart where the harmonic count changed is taken as a regular step",
             (T_KILL, T_ARCH)),
    Mutation("resume-from-label", RESUME,
             'if p["label"] or p.get("control") is None', 'if p.get("control") is None',
             "a located special point is used as the restart point", (T_KILL, T_ARCH)),
    # -- the chord (Shamanskii) corrector ---------------------------------------------------
    Mutation("chord-closing-step", CORRECTOR,
             "                if not fresh:\n                    closing, lu = True, None",
             "                if fresh:\n                    closing, lu = True, None",
             "a chord corrector ends without its closing Newton step (tangent and determinant "
             "sign from the reused factors)", (T_SN, T_STAB, T_CONT)),
    Mutation("chord-polish", CORRECTOR,
             "if _converged(fresh, sizes, uses, tol, POLISH * tol):",
             "if _converged(fresh, sizes, uses, tol, tol):",
             "a chord corrector stops at the Newton tolerance, not below it", (T_SN, T_STAB),
             harmless="the closing Newton step makes the points those of full Newton either "
                      "way; POLISH only moves the iterate whose factors give the tangent and "
                      "the determinant sign closer to the point: the folds' critical "
                      "multiplier sits at 1 to 4.2e-11 (3.5e-13 with it), as full Newton's "
                      "(8.3e-11 on the string's second fold of test_chord_branch_equals_the_"
                      "newton_branch), far inside the stability test's tolerance"),
    Mutation("chord-newton-count", CHORD,
             "d, kappa, k = sizes[0], sizes[1] / sizes[0] ** 2, 1",
             "d, kappa, k = sizes[0], sizes[1] / sizes[0], 1",
             "the step control's model of Newton's corrections takes the ratio for the "
             "quadratic constant", (T_SN, T_CONT)),
    Mutation("chord-reject", CORRECTOR,
             "if theta > REJECT or border:", "if theta > REJECT and border:",
             "a chord correction that contracts too slowly is applied", (T_SN, T_STAB, T_CONT)),
    Mutation("chord-refresh", CHORD,
             "return it + needed > opts.max_iter", "return it + needed < opts.max_iter",
             "the factorization is renewed when the chord rate would reach the tolerance",
             (T_SN, T_CONT)),
    Mutation("chord-contracted", CHORD,
             "sizes[-1] * rate / (1.0 - rate) <= tol", "sizes[-1] * rate <= tol",
             "the error left after a linearly converging corrector without the geometric "
             "sum", (T_SN, T_STAB, T_CONT),
             harmless="at a rate <= 0.25 the geometric sum is at most 4/3 of the last "
                      "correction, so the chord stops at <= 1.33 POLISH tol instead of POLISH "
                      "tol, then takes the closing Newton step, which makes the point full "
                      "Newton's either way (a smaller change than chord-polish's factor 100)"),
    # -- structured linear algebra -------------------------------------------------------------
    Mutation("lu-permutation-parity", LINALG,
             "return 1 if (perm.size - cycles) % 2 == 0 else -1",
             "return 1",
             "the determinant sign of a sparse LU ignores the row and column permutations",
             (T_SN,)),
    Mutation("rowupdate-rhs", BORDERED,
             "c = (self.row @ y - b[-1]) / self.denominator",
             "c = (self.row @ y + b[-1]) / self.denominator",
             "Sherman-Morrison with the new row's right-hand side of the wrong sign", (T_SN,)),
    Mutation("rowupdate-det-sign", BORDERED,
             "return self.lu.det_sign * (1 if self.denominator > 0 else -1)",
             "return self.lu.det_sign",
             "the determinant sign of a replaced row ignores r'^T t", (T_SN, T_CONT)),
    Mutation("levels-sign-pivots", LEVELS,
             "return -s if np.count_nonzero(piv != np.arange(piv.size)) % 2 else s",
             "return s",
             "the level LU's determinant sign ignores the row swaps", (T_SN,)),
    Mutation("levels-schur-update", LEVELS,
             "d = nxt[:, bk:bk + b1] - upd[:b1, :b1]", "d = nxt[:, bk:bk + b1] + upd[:b1, :b1]",
             "the block LU's Schur update of the next level with the wrong sign", (T_SN,)),
    Mutation("levels-border-update", LEVELS,
             "c[:, big:] -= upd[b1:, b1:]", "c[:, big:] += upd[b1:, b1:]",
             "the block LU's update of the border corner with the wrong sign", (T_SN,)),
    Mutation("levels-pivoted-solve", LEVELS,
             "seg[bk:] -= lu[bk:] @ seg[:bk]", "seg[bk:] += lu[bk:] @ seg[:bk]",
             "the pivoted elimination's forward solve with the wrong sign", (T_SN,)),
    Mutation("levels-neighbours", LEVELS,
             "np.any((lr < nl) & (lc < nl) & (np.abs(lr - lc) > 1))",
             "np.any((lr < nl) & (lc < nl) & (np.abs(lr - lc) > 2))",
             "a matrix coupling levels two apart is taken as block tridiagonal", (T_SN,)),
    Mutation("levels-growth-switch", LEVELS,
             'if method == "auto" and not self.growth <= BLOCK_GROWTH:',
             'if method == "auto" and not self.growth <= PIVOTED_GROWTH:',
             "the block LU is kept although its Schur complements grew (no pivoted fallback)",
             (T_SN, T_CONT)),
    Mutation("schur-complex-sign", SCHUR,
             "data[self.ab[0]] + 1j * data[self.ab[1]]", "data[self.ab[0]] - 1j * data[self.ab[1]]",
             "a harmonic pair is factorized as A - iB instead of A + iB", (T_FLUID, T_SN)),
    Mutation("schur-harmonic-form", SCHUR,
             "np.abs(c + b).max(initial=0.0) <= 1e-13 * scale",
             "np.abs(c - b).max(initial=0.0) <= 1e-13 * scale",
             "the harmonic form of a pair is checked as C = B instead of C = -B",
             (T_FLUID, T_SN)),
    Mutation("schur-cross-first-block", SCHUR,
             "(br >= 0) & (bc >= 0) & (br != bc)", "(br > 0) & (bc > 0) & (br != bc)",
             "the coupling check between blocks skips the first block", (T_FLUID, T_SN)),
    Mutation("schur-rr-transposed", SCHUR,
             "rpos[rows[rr]] * r.size + rpos[cols[rr]]",
             "rpos[cols[rr]] * r.size + rpos[rows[rr]]",
             "A_RR gathered transposed", (T_FLUID, T_SN)),
    # -- verification by time integration ----------------------------------------------------
    Mutation("verify-frequency", VERIFY,
             "row.ok = bool(row.error <= tol and freq_ok)", "row.ok = bool(row.error <= tol)",
             "a free-vibration point passes whatever its frequency error", (T_VER,)),
    Mutation("verify-trivial-multipliers", VERIFY,
             "k = 1 if epmc else 2", "k = 1",
             "one trivial multiplier dropped from a conservative free orbit", (T_VER,),
             harmless="shooting solves for the period and the EPMC xi, so the trivial "
                      "multipliers of a conservative orbit sit at 1 to 3e-8 (measured on the "
                      "Duffing and coupled-Duffing backbones: the largest |mu| 1.0 -> "
                      "0.99999997 and 1 + 1.9e-8 unchanged); the one left in moves |mu| by "
                      "< 1e-7, far inside UNSTABLE = 1e-3, so no decision of the check "
                      "(periods, growth bound, skipping) changes"),
    Mutation("verify-velocity-defect", VERIFY,
             '"defect": float(np.max(np.abs(dz[:nd]))),',
             '"defect": float(np.max(np.abs(dz[nd:]))),',
             "the periodicity defect measured on the velocities", (T_VER,)),
    Mutation("verify-bound", VERIFY,
             "row.ok = bool(row.defect <= tol * g and row.distance <= row.limit and freq_ok)",
             "row.ok = bool(row.defect <= tol * g or row.distance <= row.limit and freq_ok)",
             "without shooting, a point passes on the defect or the distance alone", (T_VER,)),
    Mutation("verify-unstable-periods", VERIFY,
             "row.periods = 1 if unstable else periods", "row.periods = periods",
             "an unstable orbit is integrated over every period", (T_VER,)),
    # -- the step check against jumps over a resonance tongue --------------------------------
    Mutation("tracer-no-step-check", TRACER,
             "cont.step_check = resonance_jump", "cont.step_check = None",
             "the step check against jumps over a resonance tongue is not installed",
             (T_IRES, T_SBIF)),
    Mutation("resonance-jump-growing", RESON,
             "hit = big & ((np.conj(z0) * dz).real > 0.0) & ((np.conj(z0) * z1).real < 0.0)",
             "hit = big & ((np.conj(z0) * z1).real < 0.0)",
             "a harmonic passing through zero (not growing) is taken for a jump", (T_IRES,
                                                                                    T_SBIF)),
    Mutation("resonance-jump-first", RESON,
             "big[0] = False", "big[1] = False",
             "the first harmonic (the branch's own) counted, the second left out",
             (T_IRES, T_SBIF)),
    Mutation("resonance-jump-tangent", RESON,
             "point.lam + eps * point.tangent[-1]", "point.lam",
             "the growth along the tangent without its parameter component", (T_IRES, T_SBIF)),
]
