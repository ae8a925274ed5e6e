"""The paper's dimensionless form (Sec. 2.1, Eqs. 9-11), coefficients by name.

Scaling: nominal length b_c, omega_n = sqrt(Km / M_ref) with M_ref the equivalent
mass of the reference mesh (M12 for the paper), tau = omega_n t, omega = Omega / omega_n,
translations x = X / b_c and rotations u = Rb theta / b_c.

Independent parameters (overridable by name, `with_params`):

    per gear g with a bearing:  k_gx, k_gy = K/(M_g omega_n^2); xi_gx, xi_gy = C/(2 M_g omega_n);
                                b_g = B_g / b_c
    per gear g:                 f_mg = T_g / (M_g omega_n^2 b_c Rb_g)
    per mesh (key j):           k_nj = Km/(M_1j omega_n^2); xi_nj = C/(2 M_1j omega_n);
                                b_nj = B/b_c; e_mj = E/b_c; eps_nj = Ka; psi_nj = psi (rad)
    aliases (all meshes):       b, k_a, psi_0
    run parameter:              omega

With a multi-harmonic excitation (see excitation.py; the counts are structural, set by
the gear-train file or `with_harmonics`), per mesh also

    stiffness (H_k >= 2):       phi_kj_h1 (phase of k_a); eps_nj_hH, phi_kj_hH for H = 2..H_k
    transmission error (H_e >= 2): phi_ej_h1 (phase of e_m); e_mj_hH, phi_ej_hH for H = 2..H_e

so that k/k_m = 1 + sum_H eps_H cos(H theta + phi_H), e = sum_H e_H cos(H theta + phi_H),
theta = omega tau + psi_nj; the first harmonic's amplitudes keep their names.

Derived coefficients of Eq. 11 (k_12 = k_n2 M12/M2, k_21 = k_n2 M12/M1, xi_12, xi_21,
a1 = sin(alpha), a2 = cos(alpha) where the projection has that form) are reported
and cannot be overridden: they follow from the independent ones and the masses.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from geardyn.errors import GeardynInputError, require_finite
from geardyn.model.compiled import CompiledSystem, Layout, sparse_rows
from geardyn.model.excitation import stiffness_minimum
from geardyn.model.train import GearTrain

ALIASES = {"b": "b_n", "k_a": "eps_n", "psi_0": "psi_n"}


@dataclass(frozen=True)
class ParameterInfo:
    name: str
    description: str
    unit: str = "1"
    rule: str = "nonnegative"   # "nonnegative", "positive", "finite", "fraction"


class DimensionlessSystem:
    """A gear train in the paper's dimensionless form, with named parameters.

    Instances are immutable: :meth:`with_params` returns a new system. Parameters are
    read by name (``system["omega"]``); ``parameter_names()`` lists them.

    Parameters
    ----------
    train : GearTrain
        The physical train (SI units).
    values : dict, optional
        Dimensionless parameter values replacing those computed from the train, taken
        as given: unlike :meth:`with_params` their ranges are not checked (a negative
        damping here builds a system whose runs diverge, as the divergence tests do).
        Their names must be the train's parameters.

    Raises
    ------
    GeardynInputError
        For values that break the torque balance, an unknown reference mesh, or a name
        in `values` that is not one of the train's parameters.

    Examples
    --------
    >>> import geardyn
    >>> pair = geardyn.load("single-pair")
    >>> pair.mesh_labels, round(pair["b"], 6)
    (('12',), 1.0)
    >>> pair.with_params(b=0.5)["b"]
    0.5
    """

    def __init__(self, train: GearTrain, values: dict[str, float] | None = None, variant=None):
        from geardyn.model.variants import parse_variant, transform_train

        #: model variant names (model/variants.py); () is the derived model
        self.variant = parse_variant(variant)
        #: the gear train as given; `train` is it with the physical variants applied
        self.base_train = train
        train = transform_train(self.base_train, self.variant)
        self.train = train
        ref = train.mesh(train.reference_mesh)
        self.reference_mass = train.equivalent_mass(ref)                     # kg
        self.omega_n = math.sqrt(ref.mean_stiffness / self.reference_mass)    # rad/s
        self.nominal_length = train.nominal_length                           # m
        self._info = self._parameter_info()
        physical = self._from_physical()
        if values is not None:
            for name in values:
                if name not in physical:
                    raise GeardynInputError("values", name, "is not a parameter of the train (its parameters: "
                                            + ", ".join(physical) + ")")
            physical.update(values)
        self._values = physical
        self._check_balance()
        self._check_stiffness()

    # ----------------------------------------------------------------- naming
    @property
    def name(self) -> str:
        return self.train.name

    @property
    def mesh_labels(self) -> tuple[str, ...]:
        return tuple(m.name for m in self.train.meshes)

    @property
    def mesh_gaps(self) -> np.ndarray:
        """Each mesh's dimensionless backlash b_nj (half the clearance / b_c), in mesh
        order: the compiled system's ``mesh_gap``, without compiling it."""
        return np.array([self._values[f"b_n{m.key}"] for m in self.train.meshes])

    @property
    def coordinate_labels(self) -> tuple[str, ...]:
        return tuple({"x": "x", "y": "y", "theta": "u"}[c.kind] + c.gear for c in self.train.coordinates)

    def _parameter_info(self) -> dict[str, ParameterInfo]:
        info: dict[str, ParameterInfo] = {"omega": ParameterInfo("omega", "mesh frequency Omega/omega_n", rule="positive")}
        for g in self.train.gears:
            if not g.bearing.rigid:
                for axis in "xy":
                    info[f"k_{g.name}{axis}"] = ParameterInfo(f"k_{g.name}{axis}", f"bearing stiffness of gear {g.name}, {axis}")
                    info[f"xi_{g.name}{axis}"] = ParameterInfo(f"xi_{g.name}{axis}", f"bearing damping of gear {g.name}, {axis}")
                info[f"b_{g.name}"] = ParameterInfo(f"b_{g.name}", f"bearing clearance of gear {g.name} (half)")
            info[f"f_m{g.name}"] = ParameterInfo(f"f_m{g.name}", f"torque of gear {g.name}")
        for m in self.train.meshes:
            j = m.key
            info[f"k_n{j}"] = ParameterInfo(f"k_n{j}", f"mean stiffness of mesh {m.name}", rule="positive")
            info[f"xi_n{j}"] = ParameterInfo(f"xi_n{j}", f"damping of mesh {m.name}")
            info[f"b_n{j}"] = ParameterInfo(f"b_n{j}", f"backlash of mesh {m.name} (half)")
            info[f"e_m{j}"] = ParameterInfo(f"e_m{j}", f"transmission-error amplitude of mesh {m.name}")
            info[f"eps_n{j}"] = ParameterInfo(f"eps_n{j}", f"relative stiffness variation of mesh {m.name}", rule="fraction")
            info[f"psi_n{j}"] = ParameterInfo(f"psi_n{j}", f"phase of mesh {m.name}", unit="rad", rule="finite")
        n_k, n_e = self.harmonics
        for m in self.train.meshes:
            j = m.key
            for series, n, amp, ph, what in (("stiffness", n_k, "eps_n", "phi_k", "relative stiffness variation"),
                                             ("te", n_e, "e_m", "phi_e", "transmission-error amplitude")):
                if n < 2:
                    continue
                info[f"{ph}{j}_h1"] = ParameterInfo(f"{ph}{j}_h1", f"{series} phase of harmonic 1, mesh {m.name}",
                                                    unit="rad", rule="finite")
                for h in range(2, n + 1):
                    info[f"{amp}{j}_h{h}"] = ParameterInfo(f"{amp}{j}_h{h}", f"{what} of harmonic {h}, mesh {m.name}")
                    info[f"{ph}{j}_h{h}"] = ParameterInfo(f"{ph}{j}_h{h}", f"{series} phase of harmonic {h}, "
                                                          f"mesh {m.name}", unit="rad", rule="finite")
        return info

    @property
    def harmonics(self) -> tuple[int, int]:
        """(H_k, H_e): harmonics of the stiffness and transmission-error series (structural)."""
        return self.train.harmonics

    def stiffness_series(self, mesh: str) -> tuple[tuple[float, float], ...]:
        """((eps_1, phi_1), ..., (eps_Hk, phi_Hk)) of a mesh (by key), from the current parameters."""
        v, n = self._values, self.harmonics[0]
        first = (v[f"eps_n{mesh}"], v.get(f"phi_k{mesh}_h1", 0.0))
        return (first,) + tuple((v[f"eps_n{mesh}_h{h}"], v[f"phi_k{mesh}_h{h}"]) for h in range(2, n + 1))

    def te_series(self, mesh: str) -> tuple[tuple[float, float], ...]:
        """((e_1, phi_1), ..., (e_He, phi_He)) of a mesh (by key), dimensionless (units of b_c)."""
        v, n = self._values, self.harmonics[1]
        first = (v[f"e_m{mesh}"], v.get(f"phi_e{mesh}_h1", 0.0))
        return (first,) + tuple((v[f"e_m{mesh}_h{h}"], v[f"phi_e{mesh}_h{h}"]) for h in range(2, n + 1))

    def with_harmonics(self, stiffness: int | None = None, te: int | None = None) -> "DimensionlessSystem":
        """A copy whose excitation series have (at least) these many harmonics, the new ones zero.

        The harmonic counts shape the generated equations, so they are fixed per system;
        their amplitudes and phases are ordinary parameters (`with_params`, sweeps).

        Parameters
        ----------
        stiffness, te : int, optional
            Harmonics of the stiffness and transmission-error series (>= the current count).

        Returns
        -------
        DimensionlessSystem

        Raises
        ------
        GeardynInputError
            A count that is not an integer, below 1 or below the current one.

        Examples
        --------
        >>> import geardyn
        >>> s = geardyn.load("single-pair").with_harmonics(stiffness=2)
        >>> s.harmonics, s["eps_n2_h2"]
        ((2, 1), 0.0)
        """
        import dataclasses

        from geardyn.errors import require_int

        current = self.harmonics
        wanted = []
        for name, value, now in (("stiffness", stiffness, current[0]), ("te", te, current[1])):
            n = now if value is None else require_int(f"harmonics.{name}", value, minimum=1)
            if n < now:
                raise GeardynInputError(f"harmonics.{name}", n, f"must be >= the system's {now} (harmonics are "
                                        "removed by setting their amplitudes to 0)")
            wanted.append(n)
        meshes = []
        for m in self.base_train.meshes:      # the file's meshes: the variant is applied again on top
            extra_k = ((0.0, 0.0),) * (wanted[0] - 1 - len(m.stiffness_harmonics))
            extra_e = ((0.0, 0.0),) * (wanted[1] - 1 - len(m.te_harmonics))
            meshes.append(dataclasses.replace(m, stiffness_harmonics=tuple(m.stiffness_harmonics) + extra_k,
                                              te_harmonics=tuple(m.te_harmonics) + extra_e))
        return DimensionlessSystem(dataclasses.replace(self.base_train, meshes=tuple(meshes)), dict(self._values),
                                   variant=self.variant)

    # ------------------------------------------------------------ from physics
    def _from_physical(self) -> dict[str, float]:
        t, wn, bc = self.train, self.omega_n, self.nominal_length
        v: dict[str, float] = {"omega": 1.0}
        for g in t.gears:
            if not g.bearing.rigid:
                br = g.bearing
                v[f"k_{g.name}x"] = br.stiffness_x / (g.mass * wn**2)
                v[f"k_{g.name}y"] = br.stiffness_y / (g.mass * wn**2)
                v[f"xi_{g.name}x"] = br.damping_x / (2 * g.mass * wn)
                v[f"xi_{g.name}y"] = br.damping_y / (2 * g.mass * wn)
                v[f"b_{g.name}"] = br.clearance / bc
            v[f"f_m{g.name}"] = g.torque / (g.mass * wn**2 * bc * g.base_radius)
        for m in t.meshes:
            j, M = m.key, t.equivalent_mass(m)
            v[f"k_n{j}"] = m.mean_stiffness / (M * wn**2)
            v[f"xi_n{j}"] = t.mesh_damping(m) / (2 * M * wn)
            v[f"b_n{j}"] = m.backlash / bc
            v[f"e_m{j}"] = m.te_amplitude / bc
            v[f"eps_n{j}"] = m.stiffness_variation
            v[f"psi_n{j}"] = m.phase
        n_k, n_e = self.harmonics
        for m in t.meshes:
            j = m.key
            for n, amp, ph, series, scale in ((n_k, "eps_n", "phi_k", m.stiffness_series, 1.0),
                                              (n_e, "e_m", "phi_e", m.te_series, 1.0 / bc)):
                if n < 2:
                    continue
                v[f"{ph}{j}_h1"] = series[0][1]
                for h in range(2, n + 1):
                    amplitude, phase = series[h - 1] if h <= len(series) else (0.0, 0.0)
                    v[f"{amp}{j}_h{h}"] = amplitude * scale
                    v[f"{ph}{j}_h{h}"] = phase
        return v

    # ---------------------------------------------------------------- access
    @property
    def params(self) -> dict[str, float]:
        """All independent parameters (a copy)."""
        return dict(self._values)

    def parameter_names(self) -> list[str]:
        """Every name ``system[name]`` and ``with_params(name=...)`` accept (the aliases last).

        Examples
        --------
        >>> import geardyn
        >>> geardyn.load("single-pair").parameter_names()[:3]
        ['omega', 'f_m1', 'f_m2']
        """
        return list(self._info) + list(ALIASES)

    def __getitem__(self, name: str) -> float:
        if name in ALIASES:
            values = {self._values[f"{ALIASES[name]}{m.key}"] for m in self.train.meshes}
            if len(values) != 1:
                raise GeardynInputError(name, sorted(values), "differs between meshes; ask for one mesh's name")
            return values.pop()
        self._check_name(name)
        return self._values[name]

    def coefficients_of(self, name: str) -> set[str]:
        """The independent parameters a name sets (an alias sets one per mesh)."""
        if name in ALIASES:
            return {f"{ALIASES[name]}{m.key}" for m in self.train.meshes}
        return {name}

    def check_distinct(self, given: list[tuple[str, str]]) -> None:
        """Refuse two entries of (label, parameter name) that set the same parameter.

        label: how the user gave it (``--set b_n2``, ``--param``, ``b``); the error names the
        later entry and the earlier one it collides with (a conflict is never resolved silently).
        """
        seen: list[tuple[str, str, set[str]]] = []
        for label, name in given:
            mine = self.coefficients_of(name)
            for other_label, other_name, theirs in seen:
                if mine & theirs:
                    same = "is given twice" if name == other_name else \
                        f"both set the same coefficients ({', '.join(sorted(mine & theirs))})"
                    raise GeardynInputError(label, name, f"conflicts with {other_label} ({other_name}): {same}; "
                                            "give each parameter once (a swept parameter cannot also be fixed)")
            seen.append((label, name, mine))

    def _check_name(self, name: str, value=None):
        if name not in self._info:
            derived = self.derived()
            if name in derived:
                raise GeardynInputError(name, derived[name] if value is None else value,
                                        "is derived from the masses and the independent "
                                        "parameters and cannot be set; set the independent one (e.g. k_n*, xi_n*)")
            raise GeardynInputError("parameter", name, "unknown; valid names: " + ", ".join(self.parameter_names()))

    def with_params(self, **overrides: float) -> "DimensionlessSystem":
        """A copy with some dimensionless parameters replaced (aliases apply to all meshes)."""
        values = dict(self._values)
        expanded: dict[str, float] = {}
        for name, value in overrides.items():
            if name in ALIASES:
                for m in self.train.meshes:
                    try:   # report a bad value under the name the user gave
                        self._validate(f"{ALIASES[name]}{m.key}", value)
                    except GeardynInputError as exc:
                        raise GeardynInputError(name, value, exc.rule) from None
                    expanded.setdefault(f"{ALIASES[name]}{m.key}", value)
        for name, value in overrides.items():
            if name not in ALIASES:
                self._check_name(name, value)
                expanded[name] = value
        for name, value in expanded.items():
            values[name] = self._validate(name, value)
        return DimensionlessSystem(self.base_train, values, variant=self.variant)

    def with_variant(self, variant) -> "DimensionlessSystem":
        """The same gear train under another model variant (model/variants.py).

        The parameters are recomputed from the (transformed) train; overrides of
        parameters that do not depend on the masses (clearances, transmission error,
        stiffness variation, phases, omega) are kept.

        Parameters
        ----------
        variant : None, str or sequence of str
            ``"derived"`` or ``None`` for the derived model, else names of
            ``geardyn.model.variants.VARIANTS`` joined by ``+``.

        Returns
        -------
        DimensionlessSystem

        Raises
        ------
        GeardynInputError
            For an unknown or inconsistent variant.

        Examples
        --------
        >>> import geardyn
        >>> geardyn.load("locomotive").with_variant("eq11-sign-fixed").variant
        ('eq11-sign-fixed',)
        """
        new = DimensionlessSystem(self.base_train, variant=variant)
        fresh = DimensionlessSystem(self.base_train)
        keep = {k: v for k, v in self._values.items() if k == "omega" or
                (k.startswith(("b_", "e_m", "eps_n", "psi_n")) and v != fresh._values.get(k))}
        return new.with_params(**keep) if keep else new

    def _validate(self, name: str, value) -> float:
        number = require_finite(name, value)
        rule = self._info[name].rule
        if rule == "positive" and number <= 0:
            raise GeardynInputError(name, value, "must be > 0")
        if rule in ("nonnegative", "fraction") and number < 0:
            raise GeardynInputError(name, value, "must be >= 0")
        if rule == "fraction" and number >= 1:
            raise GeardynInputError(name, value, "must be < 1 (stiffness must stay positive)")
        return number

    def _check_stiffness(self):
        for m in self.train.meshes:
            series = self.stiffness_series(m.key)
            lowest = stiffness_minimum(series)
            if lowest <= 0:
                names = [f"eps_n{m.key}"] + [f"eps_n{m.key}_h{h}" for h in range(2, len(series) + 1)]
                raise GeardynInputError(", ".join(names), [a for a, _ in series],
                                        f"the stiffness of mesh {m.name} falls to {lowest:.6g} k_m (must stay > 0)")

    def _check_balance(self):
        terms = {g.name: (1 if g.role == "input" else -1) * self._values[f"f_m{g.name}"] * g.mass
                 for g in self.train.gears}
        total, scale = sum(terms.values()), max(abs(x) for x in terms.values())
        if scale > 0 and abs(total) > 1e-6 * scale:
            raise GeardynInputError("f_m", {f"f_m{k}": self._values[f"f_m{k}"] for k in terms},
                                    f"unbalanced torques: sum of +-f_mi M_i/M_ref = {total / self.reference_mass:.6g} "
                                    "(must be 0; the input torque must equal the loads along the rigid rotation)")

    # -------------------------------------------------------------- derived
    def mass_ratios(self) -> dict[str, float]:
        """M_1j/M_ref per mesh, M_ref/M_g and M_ref Rb_g^2/I_g per gear."""
        t, r = self.train, self.reference_mass
        out = {f"m_n{m.key}": t.equivalent_mass(m) / r for m in t.meshes}
        for g in t.gears:
            out[f"mu_{g.name}"] = r / g.mass
            out[f"mu_u{g.name}"] = r * g.base_radius**2 / g.inertia
        return out

    def derived(self) -> dict[str, float]:
        """Eq. 11 coefficients that follow from the independent parameters."""
        t, v = self.train, self._values
        out = {}
        for m in t.meshes:
            j, M = m.key, t.equivalent_mass(m)
            for g_name in (m.gear_a, m.gear_b):
                other = m.gear_b if g_name == m.gear_a else m.gear_a
                g = t.gear(g_name)
                out[f"k_{other}{g_name}"] = v[f"k_n{j}"] * M / g.mass
                out[f"xi_{other}{g_name}"] = v[f"xi_n{j}"] * M / g.mass
        # a1 = sin(alpha), a2 = cos(alpha) exist only when every mesh projects the same way
        pairs = {(round(abs(m.projection[0]), 12), round(abs(m.projection[1]), 12)) for m in t.meshes}
        if len(pairs) == 1:
            out["a1"], out["a2"] = pairs.pop()
        return out

    # ---------------------------------------------------------------- arrays
    def compile(self, form: str = "full") -> CompiledSystem:
        """Arrays for the kernels: the 12-coordinate form or the reduced (Eq. 11) one."""
        from geardyn.model.variants import STRUCTURAL, VARIANT_CORRECTIONS, eq11_compiled

        structural = [v for v in self.variant if v in STRUCTURAL]
        full = self._compile_full()
        if form == "full":
            if structural:
                raise GeardynInputError("form", form, f"variant {structural[0]} is written in the reduced "
                                        "coordinates of Eq. 11: use form = 'reduced'")
            return full
        if form == "reduced":
            from geardyn.model.reduced import reduce

            reduced = reduce(full, self)
            if structural:
                return eq11_compiled(self, VARIANT_CORRECTIONS[structural[0]], reduced)
            return reduced
        raise GeardynInputError("form", form, "must be 'full' or 'reduced'")

    def projection(self) -> np.ndarray:
        """Dimensionless G: x_j = G q~ - e_j, q~ = (x, y, u) coordinates."""
        G = self.train.projection_matrix().copy()
        for k, c in enumerate(self.train.coordinates):
            if c.kind == "theta":
                G[:, k] /= self.train.gear(c.gear).base_radius
        return G

    def inverse_mass(self) -> np.ndarray:
        """mu_k = M_ref / m_k per coordinate (m_k = M, or I/Rb^2 for u)."""
        ratios = self.mass_ratios()
        return np.array([ratios[f"mu_u{c.gear}"] if c.kind == "theta" else ratios[f"mu_{c.gear}"]
                         for c in self.train.coordinates])

    def _compile_full(self) -> CompiledSystem:
        t, v = self.train, self._values
        coords = t.coordinates
        G = self.projection()
        mu = self.inverse_mass()
        bearing_coord, kb, cb, gb = [], [], [], []
        for k, c in enumerate(coords):
            if c.kind in ("x", "y"):
                bearing_coord.append(k)
                kb.append(v[f"k_{c.gear}{c.kind}"])
                cb.append(2 * v[f"xi_{c.gear}{c.kind}"])
                gb.append(v[f"b_{c.gear}"])
        nb, nm, nc = len(bearing_coord), len(t.meshes), len(coords)
        ratios = self.mass_ratios()
        khat = [v[f"k_n{m.key}"] * ratios[f"m_n{m.key}"] for m in t.meshes]
        chat = [2 * v[f"xi_n{m.key}"] * ratios[f"m_n{m.key}"] for m in t.meshes]
        force = np.zeros(nc)
        for k, c in enumerate(coords):
            if c.kind == "theta":
                g = t.gear(c.gear)
                sign = 1.0 if g.role == "input" else -1.0
                force[k] = sign * v[f"f_m{g.name}"] * g.mass * mu[k] / self.reference_mass
        n_k, n_e = self.harmonics
        layout = Layout(nb, nm, nc, n_k, n_e)
        column = np.zeros(layout.n_rows)
        column[layout.omega] = v["omega"]
        psi = np.array([v[f"psi_n{m.key}"] for m in t.meshes])
        blocks = dict(bearing_stiffness=kb, bearing_damping=cb, bearing_gap=gb, mesh_stiffness=khat,
                      mesh_damping=chat, mesh_gap=self.mesh_gaps,
                      mesh_variation=[v[f"eps_n{m.key}"] for m in t.meshes],
                      te_amplitude=[v[f"e_m{m.key}"] for m in t.meshes],
                      phase_cos=np.cos(psi), phase_sin=np.sin(psi), force=force)
        # harmonic h: A cos(h theta + phi) = (A cos phi) cos h theta - (A sin phi) sin h theta
        for name, n, series_of, first in (("stiffness", n_k, self.stiffness_series, "mesh_variation"),
                                          ("te", n_e, self.te_series, "te_amplitude")):
            if n < 2:
                continue
            series = [series_of(m.key) for m in t.meshes]
            blocks[first] = [s[0][0] * math.cos(s[0][1]) for s in series]
            blocks[f"{name}_sin_1"] = [s[0][0] * math.sin(s[0][1]) for s in series]
            for h in range(2, n + 1):
                blocks[f"{name}_cos_{h}"] = [s[h - 1][0] * math.cos(s[h - 1][1]) for s in series]
                blocks[f"{name}_sin_{h}"] = [s[h - 1][0] * math.sin(s[h - 1][1]) for s in series]
        for name, values in blocks.items():
            column[layout.block(name)] = values
        G_idx, G_val = sparse_rows(G)
        B_idx, B_val = sparse_rows(G * mu[None, :])
        bearing_idx = np.array(bearing_coord, dtype=np.int64).reshape(nb, 1)
        rot = [k for k, c in enumerate(coords) if c.kind == "theta"]
        loads, *_ = np.linalg.lstsq((G * mu[None, :])[:, rot].T, force[rot], rcond=None)
        sign = np.where(loads < 0, -1.0, 1.0)
        return CompiledSystem(
            form="full", harmonics=(n_k, n_e),
            coordinate_labels=self.coordinate_labels, mesh_labels=self.mesh_labels,
            mesh_sign=sign, bearing_coord=np.array(bearing_coord, dtype=np.int64),
            bearing_idx=bearing_idx, bearing_val=np.ones((nb, 1)), G_idx=G_idx, G_val=G_val,
            B_idx=B_idx, B_val=B_val, te_accel_coord=-np.ones(nm, dtype=np.int64),
            te_in_deformation=1.0, column=column)

    # ---------------------------------------------------------------- statics
    def static_state(self) -> np.ndarray:
        """Mean static equilibrium (positions then velocities) of the full form.

        Mesh loads from rotational equilibrium, bearing deflections from the mesh
        loads, then rotations from the mesh deformations; rigid rotation: u_first = 0.
        """
        cs = self._compile_full()
        G = self.projection()
        B = G * self.inverse_mass()[None, :]
        force = cs.get("force")
        coords = self.train.coordinates
        rot = [k for k, c in enumerate(coords) if c.kind == "theta"]
        trans = [k for k, c in enumerate(coords) if c.kind != "theta"]
        loads, *_ = np.linalg.lstsq(B[:, rot].T, force[rot], rcond=None)
        q = np.zeros(len(coords))
        bearing_force = -(B.T @ loads)
        for i, k in enumerate(cs.bearing_coord):
            kb, gap = cs.get("bearing_stiffness")[i], cs.get("bearing_gap")[i]
            if bearing_force[k] != 0:
                q[k] = bearing_force[k] / kb + math.copysign(gap, bearing_force[k])
        khat, gaps = cs.get("mesh_stiffness"), cs.get("mesh_gap")
        deformation = np.array([P / kh + math.copysign(g, P) if P != 0 else 0.0
                                for P, kh, g in zip(loads, khat, gaps)])
        angles, *_ = np.linalg.lstsq(G[:, rot], deformation - G[:, trans] @ q[trans], rcond=None)
        q[rot] = angles - angles[0]
        return np.concatenate([q, np.zeros(len(coords))])

    def static_mesh_loads(self) -> np.ndarray:
        """Static mesh force of each mesh divided by (its Km b_c): the static K_v."""
        q = self.static_state()[: len(self.coordinate_labels)]
        cs = self._compile_full()
        x = self.projection() @ q
        return x - np.clip(x, -cs.get("mesh_gap"), cs.get("mesh_gap"))

    def linear_stiffness(self, engaged_bearings: bool = True) -> np.ndarray:
        """Mass-normalised stiffness matrix of the linearised system at the static state."""
        cs = self._compile_full()
        G = self.projection()
        mu = self.inverse_mass()
        K = (G * mu[None, :]).T @ (cs.get("mesh_stiffness")[:, None] * G)
        q = self.static_state()[: len(mu)]
        for i, k in enumerate(cs.bearing_coord):
            if engaged_bearings or abs(q[k]) > cs.get("bearing_gap")[i]:
                K[k, k] += cs.get("bearing_stiffness")[i]
        return K

    def natural_frequencies(self) -> np.ndarray:
        """Dimensionless natural frequencies of the linearised system (rigid mode removed)."""
        eig = np.linalg.eigvals(self.linear_stiffness())
        w = np.sqrt(np.abs(eig.real))
        return np.sort(w[w > 1e-8])

    def mesh_sign(self) -> np.ndarray:
        """Per mesh, the sign of its static load: the drive flank is x = mesh_sign * b.

        Examples
        --------
        >>> import geardyn
        >>> geardyn.load("single-pair").mesh_sign().tolist()
        [1.0]
        """
        return self._compile_full().mesh_sign

    def __repr__(self) -> str:
        extra = f", variant={'+'.join(self.variant)!r}" if self.variant else ""
        return f"DimensionlessSystem({self.name!r}, omega_n={self.omega_n:.6g} rad/s{extra})"
