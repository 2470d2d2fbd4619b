"""The seed paper's two experiments as plans of biaxial members, and their specimens.

Example I (size effect): for each replicate a deposit is pluviated with horizontal
bedding; specimen A is trimmed out of it to H/W, B and C are trimmed out of A's
centre (the paper: "trimmed out of specimen A"), and each is consolidated to
sigma0 on its own. Example II (bedding sweep): for each replicate one deposit,
large enough for every angle, is turned by delta, trimmed and consolidated.
Replicates are independent deposits (seed ``seed + replicate``).

A member is one (factor, replicate) pair: one biaxial test. Its specimen is made
by the job that runs it (:func:`member_specimen`); deposits are shared by the
members of a replicate. Both are cached as files in the experiment's folder,
made under an exclusive lock (``filelock``) by the first job that needs them
(the others wait, then load), written to a temporary name and renamed, and
refused when they were made with other settings (their ``protocol_sha256``).

Plain Python: the Hydra side is ``experiments/paper.py``.
"""

from __future__ import annotations

import hashlib
import json
import math
import time
import warnings
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path

import numpy as np

from .checks import check_choice, check_range
from .geometry import nearest_angle
from .presets import FABRICATION, LOADING, MATERIAL, PAPER_FABRICATION

KINDS = ("size_effect", "bedding_sweep")
#: the factor dimension of each experiment (docs/experiments.md)
FACTOR = {"size_effect": "size", "bedding_sweep": "delta"}
#: margin of the deposit over the area the specimens need (dembench.specimen.fabricate's)
DEPOSIT_MARGIN = 1.15
#: largest correction of the turn (deg) with Protocol.align_bedding (the deposit holds it)
MAX_BEDDING_CORRECTION = 10.0
#: with Protocol.bedding_tolerance, the k-th further cut of a specimen is moved across its width
#: by this fraction of the width, alternately to either side (+1, -1, +2, ... of it), so that
#: it holds a quarter of its particles anew (the deposit is made to hold the moves)
RECUT_SHIFT = 0.25
#: the specimen attribute (and Protocol setting) of each friction an e0 search can be on
FRICTION_ATTRIBUTE = {"friction": "consolidation_friction", "release_friction": "release_friction"}


@dataclass(frozen=True)
class Member:
    """One biaxial test of an experiment.

    Attributes
    ----------
    kind : ``size_effect`` or ``bedding_sweep``
    factor : number of particles (size effect) or bedding angle delta in degrees (sweep)
    replicate : 0, 1, ... (the deposit)
    deposit_seed : seed of the replicate's deposit
    n_particles, delta : the specimen's size and bedding angle (deg)
    """

    kind: str
    factor: float
    replicate: int
    deposit_seed: int
    n_particles: int
    delta: float

    @property
    def name(self) -> str:
        """Run folder of the member inside the experiment's folder, e.g. ``size_4000/rep_0``."""
        return f"{FACTOR[self.kind]}_{_label(self.factor)}/rep_{self.replicate}"

    @property
    def specimen_name(self) -> str:
        return f"{FACTOR[self.kind]}_{_label(self.factor)}_rep_{self.replicate}.nc"


def _label(x) -> str:
    return f"{int(x)}" if float(x).is_integer() else f"{float(x):g}"


@dataclass
class Protocol:
    """How an experiment's specimens are made (the paper's Examples I and II).

    :meth:`paper` gives the seed paper's protocol of either experiment, the one
    ``python experiments/paper.py`` runs; the constructor's defaults are only the
    library's building blocks (one free consolidation, no e0 target, no alignment).

    Parameters
    ----------
    kind : ``size_effect`` (factors: numbers of particles) or ``bedding_sweep``
        (factors: bedding angles delta, degrees, in [0, 180))
    factors : the experiment's factor values
    replicates : independent deposits, >= 1
    n_particles : bedding sweep: every specimen's size (None for the size effect)
    delta : size effect: the bedding angle of every specimen, degrees
    seed : the deposit of replicate r is pluviated with seed ``seed + r``
    height_to_width : H/W of every specimen
    sigma0 : consolidation stress, Pa
    consolidation_friction : interparticle friction while consolidating (sets e0; the spring
        stage's for a restrained consolidation); with ``target_void_ratio`` and a free
        consolidation, the first friction the search tries (a restrained one searches
        ``consolidation["release_friction"]``, from its value on, unless
        ``void_ratio_searched`` is ``"friction"``: :attr:`searched_friction`)
    target_void_ratio : the initial void ratio every specimen is consolidated to
        (``dembench.specimen.consolidate_to_void_ratio``: the friction is searched,
        1-8 consolidations per specimen, 1-3 measured), or None for one consolidation at
        ``consolidation_friction``
    void_ratio_tolerance : accepted |e0 - target_void_ratio|
    void_ratio_slope : None, or the d e0 / d friction (> 0) that places the search's second
        trial (``consolidate_to_void_ratio``'s ``slope``); None: friction 0 or twice the first
    void_ratio_searched : None, ``"release_friction"`` or ``"friction"``: the friction the
        e0 search is on (:attr:`searched_friction`; None: the release's for a restrained
        consolidation, else the compaction's). ``"friction"`` with a restrained
        consolidation searches the spring stage's friction, from ``consolidation_friction``
        on, and runs the spring stage for every trial. Measured at 800 pentagons from a
        deposit at friction 0 (2026-12-24): neither lever reached e0 = 0.173, the release's
        0.2-1 gave 0.158-0.166 and the spring stage's 0.02-1 (released at 0.2) 0.152-0.159
    void_ratio_definition : the definition target_void_ratio is on
        (``dembench.specimen.initial_void_ratio``): "outline", global.nc's ``void_ratio``,
        or "interior", its ``void_ratio_interior``. The outline's surface voids add a share
        that shrinks with the specimen's size (0.012-0.035 at 200 pentagons, 0.005-0.021 at
        800 in the reduced size effects kept in data/experiments), so specimens of different
        sizes consolidated to one outline e0 differ in their bulk density; on the interior
        one they do not
    normal_stiffness : k_n of the consolidation, Pa (the biaxial test's)
    pluviation : further keyword arguments of ``dembench.specimen.pluviate``
        (shapes, deposition stiffness, max_steps...)
    consolidation : further keyword arguments of ``dembench.specimen.consolidate``
        (tolerance, max_steps, rattlers...)
    align_bedding : cut the specimen out of the deposit (A for the size effect) with
        ``dembench.specimen.trim_at_bedding``, so that its long axes point at delta
        before consolidation, rather than turning the deposit by delta exactly
    bedding_tolerance : bedding sweep with ``align_bedding``: deg, > 0, or None. A
        consolidated specimen whose long axes point further than this from delta is
        replaced by another cut of the deposit at delta, moved across its width by
        RECUT_SHIFT of it (:meth:`recut_shift`), consolidated in turn, up to
        ``bedding_attempts`` cuts in all; the first within the tolerance is kept, else the
        nearest (docs/experiments.md, "Keeping the bedding")
    bedding_attempts : cuts at most per specimen with ``bedding_tolerance``, >= 1
    """

    kind: str
    factors: tuple
    replicates: int
    n_particles: int | None = None
    delta: float = 0.0
    seed: int = 0
    height_to_width: float = FABRICATION.height_to_width
    sigma0: float = LOADING.sigma3
    consolidation_friction: float = FABRICATION.consolidation_friction
    normal_stiffness: float = MATERIAL.normal_stiffness
    target_void_ratio: float | None = None
    void_ratio_tolerance: float = 0.005
    void_ratio_slope: float | None = None
    void_ratio_searched: str | None = None
    void_ratio_definition: str = "outline"
    pluviation: dict = field(default_factory=dict)
    consolidation: dict = field(default_factory=dict)
    align_bedding: bool = False
    bedding_tolerance: float | None = None
    bedding_attempts: int = 3

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ValueError(f"kind = {self.kind!r}: allowed values {KINDS}")
        self.factors = tuple(float(f) for f in self.factors)
        if not self.factors:
            raise ValueError("factors: need at least one value")
        if len(set(self.factors)) != len(self.factors):
            raise ValueError(f"factors = {list(self.factors)}: values must differ")
        self.replicates = check_range("replicates", self.replicates, 1, integer=True)
        if self.target_void_ratio is not None and not 0.0 < self.target_void_ratio < 2.0:
            raise ValueError(f"target_void_ratio = {self.target_void_ratio!r}: allowed range "
                             f"(0, 2), or None to consolidate at consolidation_friction")
        check_range("void_ratio_tolerance", self.void_ratio_tolerance, 0.0, 0.5, low_open=True,
                    high_open=True)
        if self.void_ratio_slope is not None and not 0.0 < self.void_ratio_slope < math.inf:
            raise ValueError(f"void_ratio_slope = {self.void_ratio_slope!r}: allowed range "
                             f"(0, inf), or None to bracket from friction 0")
        from .specimen import RATTLER_MODES, ROTATION_MODES

        check_choice("consolidation.rotation", self.consolidation.get("rotation", "free"),
                     ROTATION_MODES)
        if self.void_ratio_searched not in (None, *FRICTION_ATTRIBUTE):
            raise ValueError(f"void_ratio_searched = {self.void_ratio_searched!r}: allowed values "
                             f"{tuple(FRICTION_ATTRIBUTE)}, or None (the release's friction for a "
                             f"restrained consolidation, else the compaction's)")
        if self.void_ratio_searched == "release_friction" and \
                self.consolidation.get("rotation") != "restrained":
            raise ValueError("void_ratio_searched = 'release_friction': only a restrained "
                             "consolidation has a release (consolidation rotation 'restrained')")

        from .specimen import VOID_RATIO_DEFINITIONS

        if self.void_ratio_definition not in VOID_RATIO_DEFINITIONS:
            raise ValueError(f"void_ratio_definition = {self.void_ratio_definition!r}: allowed "
                             f"values {tuple(VOID_RATIO_DEFINITIONS)}")
        if self.consolidation.get("rattlers", "excluded") not in RATTLER_MODES:
            raise ValueError(f"consolidation.rattlers = {self.consolidation['rattlers']!r}: "
                             f"allowed values {RATTLER_MODES}")
        if self.target_void_ratio is not None:
            # the friction the search starts from: it tries frictions up to 1
            from .specimen import RELEASE_FRICTION

            name = FRICTION_ATTRIBUTE[self.searched_friction]
            first = self.consolidation_friction if name == "consolidation_friction" \
                else self.consolidation.get(name, RELEASE_FRICTION)
            if not 0.0 <= first < 1.0:
                raise ValueError(f"{name} = {first!r}: allowed range [0, 1) with a "
                                 f"target_void_ratio (the search's first trial; it tries "
                                 f"frictions up to 1)")
        self.bedding_attempts = check_range("bedding_attempts", self.bedding_attempts, 1,
                                            integer=True)
        if self.bedding_tolerance is not None:
            if not 0.0 < self.bedding_tolerance < 90.0:
                raise ValueError(f"bedding_tolerance = {self.bedding_tolerance!r}: allowed "
                                 f"range (0, 90) degrees, or None to keep the first cut")
            if self.kind != "bedding_sweep" or not self.align_bedding:
                raise ValueError(f"bedding_tolerance = {self.bedding_tolerance!r}: only the "
                                 f"bedding sweep with align_bedding cuts again (the size "
                                 f"effect's B and C are cut from A, which one member cannot "
                                 f"re-cut); set it to None (null in a config)")
        if self.kind == "size_effect":
            if any(not f.is_integer() or f < 10 for f in self.factors):
                raise ValueError(f"factors = {list(self.factors)}: numbers of particles, "
                                 f"integers >= 10")
            if self.n_particles is not None:
                raise ValueError("n_particles: the size effect's sizes are its factors; "
                                 "leave it null")
        else:
            if any(not 0.0 <= f < 180.0 for f in self.factors):
                raise ValueError(f"factors = {list(self.factors)}: bedding angles, allowed "
                                 f"range [0, 180) degrees")
            if self.n_particles is None or int(self.n_particles) < 10:
                raise ValueError(f"n_particles = {self.n_particles!r}: the bedding sweep's "
                                 f"specimen size, allowed range >= 10")
            self.n_particles = int(self.n_particles)

    @classmethod
    def paper(cls, kind: str, factors, replicates: int = 3, *, pluviation: dict | None = None,
              consolidation: dict | None = None, **changes) -> "Protocol":
        """The seed paper's protocol of ``kind``: the specimens ``experiments/paper.py`` makes.

        Parameters
        ----------
        kind : "size_effect" or "bedding_sweep"
        factors : numbers of particles (size effect) or bedding angles, deg (sweep)
        replicates : independent deposits, >= 1
        pluviation, consolidation : further keyword arguments of ``dembench.specimen.pluviate``
            and ``consolidate``; they win over the ones made from the settings below
        **changes : a :class:`dembench.presets.PaperFabrication` setting (default: the
            experiment's, ``presets.SIZE_EFFECT`` or ``presets.BEDDING_SWEEP``),
            ``consolidation_rattlers`` ("excluded" or "included"), or another field of
            Protocol (``n_particles``, required for the sweep; ``delta``, ``sigma0``...)

        Returns
        -------
        Protocol, with the digest of the same experiment made by its Hydra command.

        Examples
        --------
        >>> Protocol.paper("size_effect", (800, 400, 200)).target_void_ratio
        0.173
        >>> Protocol.paper("bedding_sweep", (0, 45, 90), n_particles=200).seed
        100
        """
        from .specimen import RAIN_DEFAULTS, RATTLER_MODES, RELEASE_FRICTION, ROTATION_MODES

        check_choice("kind", kind, KINDS)
        chosen = asdict(PAPER_FABRICATION[kind])
        own = {f.name for f in fields(cls)} - {"kind", "factors", "replicates", "pluviation",
                                                "consolidation"} - set(chosen)
        unknown = sorted(set(changes) - set(chosen) - own - {"consolidation_rattlers"})
        if unknown:
            raise TypeError(f"Protocol.paper: {', '.join(unknown)}: not a setting; allowed "
                            f"{', '.join(sorted({*chosen, *own, 'consolidation_rattlers'}))}")
        chosen.update({k: v for k, v in changes.items() if k in chosen})
        rattlers = check_choice("consolidation_rattlers",
                                changes.get("consolidation_rattlers", "excluded"), RATTLER_MODES)
        rotation = check_choice("consolidation_rotation", chosen.pop("consolidation_rotation"),
                                ROTATION_MODES)
        # the rain's fabric and material, stated in the protocol (its digest holds them)
        rain = {k: RAIN_DEFAULTS[k] for k in ("spread", "mean_size", "size_range",
                                              "aspect_ratio", "normal_stiffness", "density")}
        held = {}
        # pluviate's and consolidate's own defaults are left out of the dicts, so that the
        # experiments made before these settings existed keep their digests
        deposition_friction = chosen.pop("deposition_friction")
        if deposition_friction != RAIN_DEFAULTS["friction"]:
            rain["friction"] = deposition_friction
        release_friction = chosen.pop("release_friction")
        if rotation != "free":
            held["rotation"] = rotation
            if release_friction != RELEASE_FRICTION:
                held["release_friction"] = release_friction
        if rattlers != "excluded":
            held["rattlers"] = rattlers
        rain.update(pluviation or {})
        held.update(consolidation or {})
        return cls(kind=kind, factors=tuple(factors), replicates=replicates, pluviation=rain,
                   consolidation=held, **chosen, **{k: v for k, v in changes.items() if k in own})

    @property
    def searched_friction(self) -> str:
        """The friction a target_void_ratio is searched on (consolidate_to_void_ratio's ``searched``).

        A restrained consolidation keeps the bedding through its spring stage, and
        its release sets e0; a free one's compaction does. ``void_ratio_searched`` overrides.
        """
        if self.void_ratio_searched is not None:
            return self.void_ratio_searched
        return "release_friction" if self.consolidation.get("rotation") == "restrained" \
            else "friction"

    # ------------------------------------------------------------------ members

    def members(self) -> list[Member]:
        """Every member, factor-major (index = factor position x replicates + replicate).

        The replicate varies fastest, so that jobs started together work on
        different deposits.
        """
        out = []
        for f in self.factors:
            for r in range(self.replicates):
                size = int(f) if self.kind == "size_effect" else self.n_particles
                delta = float(self.delta) if self.kind == "size_effect" else f
                out.append(Member(self.kind, int(f) if self.kind == "size_effect" else f, r,
                                  self.seed + r, size, delta))
        return out

    def recut_shift(self, k: int) -> float:
        """Move of the k-th cut of a specimen across its width, in widths (0 for the first)."""
        return RECUT_SHIFT * ((k + 1) // 2) * (1 if k % 2 else -1)

    def deposit_size(self) -> tuple[int, float]:
        """(particles, H/W) of a deposit that holds every specimen of a replicate.

        A W x H specimen turned by delta needs a box of (W cos + H sin) x (W sin +
        H cos); the deposit covers the largest of these over the angles, with the
        margin of ``fabricate`` (for delta = 0 alone this is fabricate's deposit);
        with ``align_bedding``, over every turn within MAX_BEDDING_CORRECTION of them; with
        ``bedding_tolerance``, for a specimen widened by the largest recut moves.
        """
        h = float(self.height_to_width)
        widen = 1.0
        if self.bedding_tolerance is not None:
            widen += 2.0 * max(abs(self.recut_shift(k)) for k in range(self.bedding_attempts))
        deltas = [self.delta] if self.kind == "size_effect" else list(self.factors)
        if self.align_bedding:
            deltas = np.concatenate([np.linspace(d - MAX_BEDDING_CORRECTION,
                                                 d + MAX_BEDDING_CORRECTION, 81) for d in deltas])
        n = max(int(f) for f in self.factors) if self.kind == "size_effect" \
            else self.n_particles
        d = np.radians(np.asarray(deltas) % 180.0)
        c, s = np.abs(np.cos(d)), np.abs(np.sin(d))
        bw, bh = float(np.max(widen * c + h * s)), float(np.max(widen * s + h * c))
        return int(math.ceil(DEPOSIT_MARGIN * bw * bh / h * n)) + 20, bh / bw

    def digest(self) -> str:
        """sha256 of the settings that fix the specimens (checked when a cached file is used)."""
        d = asdict(self)
        d["factors"] = list(d["factors"])
        # keys at their off values are left out: the digests of experiments made before them
        d.pop("void_ratio_searched")       # said by searched_friction below, when not "friction"
        if d["void_ratio_slope"] is None or d["target_void_ratio"] is None:
            del d["void_ratio_slope"]                 # unset, or no search to place
        if d["target_void_ratio"] is None or d["void_ratio_definition"] == "outline":
            del d["void_ratio_definition"]
        if d["target_void_ratio"] is None:
            del d["target_void_ratio"], d["void_ratio_tolerance"]
        if not d["align_bedding"]:
            del d["align_bedding"]
        elif self.kind == "size_effect":
            d["aligned_within_a"] = True     # B and C turned within A since 2026-12-24
        if d["bedding_tolerance"] is None:
            del d["bedding_tolerance"], d["bedding_attempts"]
        if d.get("target_void_ratio") is not None and self.searched_friction != "friction":
            d["searched_friction"] = self.searched_friction
        # consolidate's stop criterion left the rattlers out from 2026-12-23 on: the
        # specimens made before, with them counted, keep their digests
        if d["consolidation"].pop("rattlers", "excluded") == "excluded":
            d["rattlers"] = "excluded"
        return hashlib.sha256(json.dumps(d, sort_keys=True, default=float).encode()).hexdigest()

    def deposit_digest(self) -> str:
        """sha256 of what fixes a deposit (its size, aspect and the pluviation settings)."""
        n, aspect = self.deposit_size()
        text = json.dumps(dict(n=n, aspect=aspect, pluviation=self.pluviation), sort_keys=True,
                          default=float)
        return hashlib.sha256(text.encode()).hexdigest()


# --------------------------------------------------------------------------- the specimens

def cached_specimen(path, make, digest: str):
    """The Specimen in ``path``, made by ``make(progress_folder)`` first if it does not exist.

    One process makes it, under an exclusive lock on ``<path>.lock``; the others
    wait for the lock and load the file. ``Specimen.save`` writes a temporary name
    and renames it, so a killed maker leaves no partial file; ``make`` keeps its
    checkpoints in ``<path>.progress/``, so that the next maker resumes where a
    killed one stopped, and the folder is removed once the file is written. A
    file made with other settings (its attribute ``protocol_sha256`` differs
    from ``digest``) is refused (ValueError) rather than used.
    """
    import shutil

    from filelock import FileLock

    from .specimen import Specimen

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with FileLock(str(path) + ".lock"):
        if path.exists():
            sp = Specimen.load(path)
            if sp.attrs.get("protocol_sha256") != digest:
                raise ValueError(f"{path}: made with other settings than this experiment's "
                                 f"(protocol_sha256 {sp.attrs.get('protocol_sha256')!r}, "
                                 f"expected {digest!r}); delete it, or give the experiment "
                                 f"another folder")
            return sp
        t0, c0 = time.perf_counter(), time.process_time()
        progress = path.with_name(path.name + ".progress")
        resumed = progress.exists()
        sp = make(progress)
        # times of this process only: made_resumed = 1 says a killed maker's took part
        sp.attrs.update(protocol_sha256=digest, made_wall_time_s=time.perf_counter() - t0,
                        made_cpu_time_s=time.process_time() - c0, made_resumed=int(resumed))
        sp.save(path)
        shutil.rmtree(progress, ignore_errors=True)
        return sp


def deposit(protocol: Protocol, replicate: int, folder, progress=None):
    """The replicate's pluviated deposit (cached in ``folder/deposits``)."""
    from .specimen import pluviate

    n, aspect = protocol.deposit_size()
    seed = protocol.seed + int(replicate)
    path = Path(folder) / "deposits" / f"deposit_rep_{replicate}_seed_{seed}.nc"

    # a rain the scale cuts short on purpose (max_steps given) warns; the default cap refuses
    cut_short = "max_steps" in protocol.pluviation

    def make(work):
        with warnings.catch_warnings():
            if not cut_short:
                warnings.simplefilter("ignore", UserWarning)
            dep = pluviate(n, height_to_width=aspect, seed=seed, progress=progress,
                           checkpoint_dir=work, **protocol.pluviation)
        if not dep.attrs["deposit_settled"] and not cut_short:
            raise ValueError(f"{path.name}: the rain of {n} pentagons had not settled after "
                             f"{dep.attrs['deposition_steps']} steps; raise "
                             f"experiment.scales.<scale>.pluviation.max_steps and run the same "
                             f"command again (it goes on from {work})")
        return dep

    return cached_specimen(path, make, protocol.deposit_digest())


def trimmed_specimen(protocol: Protocol, member: Member, dep, cut: int = 0):
    """The member's specimen cut out of the deposit ``dep``, before consolidation.

    Size effect: A (the largest size) is trimmed out of the deposit, every other
    size out of A's centre. Bedding sweep: the deposit is turned by delta and trimmed. With
    ``align_bedding`` the turn is delta plus the correction of
    ``dembench.specimen.trim_at_bedding`` (for B and C, a turn within A, bounded by
    :func:`largest_turn_inside`); ``cut`` = k > 0 moves the cut across its
    width by ``protocol.recut_shift(k)`` widths (another specimen at the same bedding,
    for one rejected after consolidation).
    """
    from .specimen import rotate, trim, trim_at_bedding

    h = protocol.height_to_width
    if protocol.kind == "size_effect":
        big = max(int(f) for f in protocol.factors)
        if protocol.align_bedding:
            a = trim_at_bedding(dep, protocol.delta, big, h, MAX_BEDDING_CORRECTION)
        else:
            a = trim(rotate(dep, protocol.delta) if protocol.delta else dep, big, h)
        if member.n_particles == big:
            return a
        if not protocol.align_bedding:
            return trim(a, member.n_particles, h)
        # B and C out of A's centre, turned within A (by at most what keeps them inside it)
        # so that their own long axes point at delta: A's fabric varies across it by a few deg
        limit = largest_turn_inside(a, member.n_particles, h, MAX_BEDDING_CORRECTION)
        cut = trim_at_bedding(a, protocol.delta, member.n_particles, h, limit,
                              source_delta=protocol.delta)
        _check_inside(cut, a, h)
        cut.attrs["parent_bedding_correction"] = a.attrs["bedding_correction"]
        return cut
    if protocol.align_bedding:
        first = trim_at_bedding(dep, member.delta, member.n_particles, h, MAX_BEDDING_CORRECTION)
        if not cut:
            return first
        width = 2.0 * first.attrs["trim_half_width"]
        return trim_at_bedding(dep, member.delta, member.n_particles, h, MAX_BEDDING_CORRECTION,
                               offset=protocol.recut_shift(cut) * width)
    return trim(rotate(dep, member.delta), member.n_particles, h)


def _turned_extents(half_width: float, height_to_width: float, degrees: float):
    """Half extents (x, y) of a half_width x (height_to_width half_width) rectangle turned."""
    c, s = abs(math.cos(math.radians(degrees))), abs(math.sin(math.radians(degrees)))
    return half_width * (c + height_to_width * s), half_width * (s + height_to_width * c)


def largest_turn_inside(parent, n_particles: int, height_to_width: float, limit: float) -> float:
    """The largest turn (deg, <= limit, in steps of 0.25) at which a centred cut of
    ``n_particles`` with the given H/W still lies inside ``parent``'s trimmed rectangle.

    The cut's half width is estimated from the parent's at equal density (sqrt of the
    particle ratio); one largest circumradius of slack covers the granularity.
    """
    half = parent.attrs["trim_half_width"]
    slack = float(parent.shapes.circumradius.max())
    inner = half * math.sqrt(n_particles / parent.n) + slack
    for k in range(int(np.floor(limit / 0.25 + 1e-9)), -1, -1):
        x, y = _turned_extents(inner, height_to_width, 0.25 * k)
        if x <= half and y <= height_to_width * half:
            return 0.25 * k
    return 0.0


def _check_inside(cut, parent, height_to_width: float) -> None:
    """Refuse a cut whose rectangle of centres leaves its parent's (a corner would be missing).

    Both rectangles are centred on their boxes' centres (``trim`` builds the box about its
    centre); the cut's, turned back by its correction about the parent's (``rotate``'s pivot),
    is offset from the parent's by the gap between the parent's centroid and box centre.
    """
    t = math.radians(cut.attrs["bedding_correction"])
    half = cut.attrs["trim_half_width"]
    parent_centre = 0.5 * (parent.box[:2] + parent.box[2:])
    dx, dy = 0.5 * (cut.box[:2] + cut.box[2:]) - parent_centre     # in the turned frame
    ox = abs(math.cos(t) * dx + math.sin(t) * dy)                    # back in the parent's
    oy = abs(-math.sin(t) * dx + math.cos(t) * dy)
    x, y = _turned_extents(half, height_to_width, cut.attrs["bedding_correction"])
    x, y = x + ox, y + oy
    outer = parent.attrs["trim_half_width"]
    if x > outer or y > height_to_width * outer:
        raise ValueError(f"a cut of {cut.n} turned by {cut.attrs['bedding_correction']:g} deg "
                         f"reaches outside the {parent.n}-particle specimen it is cut from "
                         f"(half extents {x:.4g} x {y:.4g} m against {outer:.4g} x "
                         f"{height_to_width * outer:.4g} m); cut a smaller specimen")


def _consolidated(protocol: Protocol, member: Member, cut, work, progress):
    """``cut`` consolidated as the protocol says (to target_void_ratio when it has one)."""
    from .specimen import consolidate, consolidate_to_void_ratio

    kw = dict(normal_stiffness=protocol.normal_stiffness, progress=progress,
              **protocol.consolidation)
    if protocol.target_void_ratio is None:
        return consolidate(cut, protocol.sigma0, protocol.consolidation_friction,
                           checkpoint_dir=work, **kw)
    # A small specimen may stay looser than the target even at friction 0: one
    # member must not stop the experiment; the validation reports its e0.
    return consolidate_to_void_ratio(cut, protocol.target_void_ratio, protocol.sigma0,
                                     protocol.void_ratio_tolerance,
                                     protocol.consolidation_friction, out_of_reach="nearest",
                                     checkpoint_dir=work, searched=protocol.searched_friction,
                                     slope=protocol.void_ratio_slope,
                                     definition=protocol.void_ratio_definition, **kw)


def member_specimen(protocol: Protocol, member: Member, folder, progress=None) -> Path:
    """The member's consolidated specimen file (made once, cached in ``folder/specimens``).

    Its attributes record the member (experiment, factor, replicate, deposit
    seed) and the long-axis fabric after consolidation (``delta_measured`` in
    degrees, nearest to the nominal delta, and ``anisotropy``). With the protocol's
    ``bedding_tolerance``, also the cuts made, ``bedding_cuts``, and each one's
    |deviation| from delta after consolidation (deg, comma-separated,
    ``bedding_cut_deviations``); the kept cut's move is ``cut_offset`` (m, absent for the
    first).
    """
    path = Path(folder) / "specimens" / member.specimen_name
    tolerance = protocol.bedding_tolerance

    def make(work):
        dep = deposit(protocol, member.replicate, folder, progress)
        if tolerance is None:
            sp = _consolidated(protocol, member, trimmed_specimen(protocol, member, dep), work,
                               progress)
        else:
            # The release turns a 200-pentagon specimen by up to ~3 deg, differently for
            # each cut (aiming a cut against the last one's turn did not help:
            # docs/experiments.md), so a specimen that misses is replaced by another one of
            # the deposit at the same bedding, a quarter of its particles new, as a laboratory
            # remakes one that fails its checks. Each cut is deterministic and keeps its own
            # checkpoints. The bedding alone decides: e0 was searched for every cut.
            tried = []
            for k in range(protocol.bedding_attempts):
                one = _consolidated(protocol, member, trimmed_specimen(protocol, member, dep, k),
                                    Path(work) / f"cut_{k}", progress)
                off = abs(nearest_angle(one.attrs["delta_measured"], member.delta) - member.delta)
                tried.append((off if np.isfinite(off) else np.inf, one))
                if off <= tolerance:
                    break
            best, sp = min(tried, key=lambda t: t[0])
            sp.attrs.update(bedding_cuts=len(tried),
                            bedding_cut_deviations=",".join(f"{t[0]:.4f}" for t in tried))
            if best > tolerance:
                warnings.warn(f"{member.specimen_name}: the long axes point {best:.2f} deg from "
                              f"delta in the nearest of {len(tried)} cut(s), more than "
                              f"bedding_tolerance {tolerance:g}; it is used", stacklevel=2)
        if protocol.target_void_ratio is not None and not sp.attrs["void_ratio_reached"]:
            searched = protocol.searched_friction
            f = float(sp.attrs[FRICTION_ATTRIBUTE[searched]])
            why = (" (the densest this protocol gets)" if f == 0.0 else "")
            warnings.warn(f"{member.specimen_name}: e0 ({protocol.void_ratio_definition}) = "
                          f"{sp.attrs['initial_void_ratio']:.4f}"
                          f" after {len(sp.attrs['trial_frictions'].split(','))} "
                          f"consolidations, not within {protocol.void_ratio_tolerance:g} of "
                          f"target_void_ratio {protocol.target_void_ratio:g}; the nearest, at "
                          f"{searched} {f:g}{why}, is used (attribute void_ratio_reached = 0)",
                          stacklevel=2)
        # consolidate measured the fabric; the direction is written next to the nominal delta
        sp.attrs.update(experiment=member.kind, factor=float(member.factor),
                        replicate=int(member.replicate), deposit_seed=int(member.deposit_seed),
                        delta_nominal=float(member.delta),
                        delta_measured=nearest_angle(sp.attrs["delta_measured"], member.delta))
        return sp

    cached_specimen(path, make, protocol.digest())
    return path
