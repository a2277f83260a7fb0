"""The experiments' methods: one row per line of the report's tables (:data:`METHODS`).

Everything the experiments do to a method reads its row here: ``grasp-mars-reproduce`` and
``grasp-mars-demo`` train and evaluate the rows their config selects (:func:`selected`, run by
:mod:`grasp_mars.experiments.reproduce`), the aggregation names and groups them
(:mod:`~.aggregate`), the report orders its tables by the table's order (:mod:`~.report`), and
the lerobot stages read a lerobot row's export (:mod:`~.lerobot_stages`). A new method is one
new row (and, for a new kind of training, one branch in ``reproduce``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from grasp_mars.constants import FIXED_WRIST_ACTION_DIM

SCRIPTED, MARS, BASELINE, LEROBOT = "scripted", "mars", "baseline", "lerobot"
"""Kinds of row: a scripted policy (no training); MARS-TD3-BC on one of MARS's latent spaces
(needs that MARS model, trained per seed); a TD3-BC baseline on the encoded dataset; one of
lerobot's policies, trained by ``lerobot-train`` on the dataset exported for it."""

SELECT, ACTOR, OWN = "select", "actor", "own"
"""How a trained row acts: SELECT, by ranking candidates with the run's selection
(ReproduceConfig.candidates, refine_iters, flip_average); ACTOR, the actor's latent alone
(candidates 0, whatever the folder says); OWN, as its folder's config says."""

RUN_CRITIC, MLP_CRITIC = "run", "mlp"
"""A TD3-BC row's critic: RUN_CRITIC, the run's sequence critic and gamma (ReproduceConfig.critic
and discount); MLP_CRITIC, TD3BCConfig's defaults (sfujim's MLP, gamma 0.99)."""

COMPARISON, SINGLE_STEP, CHANGE, PATHS = "comparison", "single_step", "change", "paths"
"""Groups: COMPARISON, what the headline must lead by the goal's margin on GSR and DR (methods
that differ from it in the action representation or in how it is learned); SINGLE_STEP, the
baselines whose MSR it must lead; CHANGE, the rows of "what each change buys" (the paper's
configuration, then each change added); PATHS, the rows whose first-seed round 0 the report's
``replay_paths.png`` shows."""

HEADLINE = "mars_td3bc"
"""The row the goal is about."""
LEROBOT_TRAIN = "lerobot-train"
"""A row's trainer (``Method.trainer``) when lerobot's own command trains it."""
LEROBOT_TRAINED = "mars_td3bc_lerobot"
"""The headline trained by lerobot-train instead (its paired check, summary ``lerobot_train``)."""

VARIANTS: dict[str, dict] = {
    "mars": {},
    "no_v": {"use_scale": False},
    "no_dynamics": {"use_dynamics": False},
    "plain_vae": {"use_scale": False, "use_dynamics": False},
    "fixed_wrist": {"action_dim": FIXED_WRIST_ACTION_DIM},
}
"""MARS and its ablations (ReproduceConfig.variants): MarsConfig fields that differ from MARS's
(over the run's recipe). fixed_wrist is the paper's configuration of the hand: waypoints
(x, y, z, gripper), the wrist held at yaw 0."""

CRITICS: dict[str, dict] = {"grasp_map": {"grasp_map": True}, "mlp": {}}
"""The sequence rows' critic (ReproduceConfig.critic): TD3BCConfig fields."""


@dataclass(frozen=True)
class Method:
    label: str
    """The report's name (:func:`grasp_mars.experiments.aggregate.label` names a few rows'
    settings from the run's config instead)."""
    kind: str
    """SCRIPTED | MARS | BASELINE | LEROBOT."""
    policy: str
    """The policy type evaluated (``--policy.type``; lerobot's type for a LEROBOT row)."""
    latent: str = ""
    """MARS rows: the MARS latent space (a key of :data:`VARIANTS`) the row acts in."""
    critic: str = ""
    """TD3-BC rows: RUN_CRITIC | MLP_CRITIC."""
    train: dict = field(default_factory=dict)
    """TD3-BC rows: policy config fields on top of the critic's."""
    acting: str = OWN
    """Trained rows: SELECT | ACTOR | OWN."""
    reuses: str = ""
    """A row that evaluates another row's trained folders instead of training its own."""
    needs: str = ""
    """What else must hold for the run to include the row: a ReproduceConfig flag that must be
    true (paper_row, grasp_features), "candidates" (> 0: the actor-alone row is what the
    selection adds to), or "recorder" (the recording policy is not the depth pick)."""
    folder: str = ""
    """Trained rows: the training folder's name prefix (default: the row's name)."""
    groups: tuple[str, ...] = ()
    """Of COMPARISON, SINGLE_STEP, CHANGE, PATHS."""
    packed: bool = False
    """Also evaluated on the packed layout (ReproduceConfig.packed); its row is NAME_packed."""
    unseen: bool = False
    """Also evaluated on the unseen family, the shapes no training set holds (ReproduceConfig.
    unseen; --scene.objects=unseen): its rows NAME_unseen (pile) and, for a packed row,
    NAME_unseen_packed."""
    episodes: str = ""
    """LEROBOT rows: the exported interactions (all | successes)."""
    image: str = ""
    """LEROBOT rows: the image the policy sees (depth | heightmap)."""
    trainer: str = ""
    """Trained rows: "" (grasp-mars-train) | LEROBOT_TRAIN (lerobot-train, on the dataset's
    chunk view, with the row's fields as --policy.* flags)."""

    @property
    def sequence(self) -> bool:
        """A learned row whose actions are whole sequences (diagnosed with its critic)."""
        return self.kind == MARS or (self.kind == BASELINE and self.critic == RUN_CRITIC)


METHODS: dict[str, Method] = {
    "mars_td3bc": Method(
        "MARS-TD3-BC (headline)", MARS, "mars_td3bc", latent="mars", critic=RUN_CRITIC,
        acting=SELECT, folder="mars_td3bc_mars", groups=(CHANGE, PATHS), packed=True,
        unseen=True,
    ),
    "mars_td3bc_actor": Method(
        "MARS-TD3-BC, actor alone", MARS, "mars_td3bc", latent="mars", critic=RUN_CRITIC,
        acting=ACTOR, reuses="mars_td3bc", needs="candidates", groups=(CHANGE,),
    ),
    LEROBOT_TRAINED: Method(
        "MARS-TD3-BC trained by lerobot-train (the headline's data, MARS model and settings)",
        MARS, "mars_td3bc", latent="mars", critic=RUN_CRITIC, acting=SELECT,
        trainer=LEROBOT_TRAIN, needs="lerobot_train",
    ),
    "mars_td3bc_paper": Method(
        "MARS-TD3-BC, paper-faithful (MLP critic, gamma 0.99, actor alone)", MARS, "mars_td3bc",
        latent="mars", critic=MLP_CRITIC, needs="paper_row", folder="mars_td3bc_mars",
        groups=(CHANGE, PATHS),
    ),
    "mars_td3bc_gf": Method(
        "MARS-TD3-BC, grasp-feature critic (gamma 0.99, actor alone)", MARS, "mars_td3bc",
        latent="mars", critic=MLP_CRITIC, train={"grasp_features": True}, needs="grasp_features",
    ),
    "mars_td3bc_fixed_wrist": Method(
        "MARS-TD3-BC, fixed wrist (the paper's hand: x, y, z and the gripper, yaw 0)", MARS,
        "mars_td3bc", latent="fixed_wrist", critic=RUN_CRITIC, acting=SELECT,
        groups=(COMPARISON,),
    ),
    "td3bc": Method(
        "TD3-BC (vanilla)", BASELINE, "td3bc", critic=MLP_CRITIC,
        groups=(COMPARISON, SINGLE_STEP, PATHS),
    ),
    "multistep_td3bc": Method(
        "Multistep TD3-BC", BASELINE, "multistep_td3bc", critic=RUN_CRITIC,
        groups=(COMPARISON, PATHS),
    ),
    "multistep_td3bc_select": Method(
        "Multistep TD3-BC, equal selection (the headline's candidates and refinement)",
        BASELINE, "multistep_td3bc", critic=RUN_CRITIC, acting=SELECT,
        reuses="multistep_td3bc", needs="candidates", groups=(COMPARISON,),
    ),
    "dense_td3bc": Method(
        "Dense-observation TD3-BC", BASELINE, "dense_td3bc", critic=MLP_CRITIC,
        groups=(COMPARISON, SINGLE_STEP),
    ),
    "frameskip_td3bc": Method(
        "Frameskip TD3-BC", BASELINE, "frameskip_td3bc", critic=MLP_CRITIC,
        groups=(COMPARISON, SINGLE_STEP),
    ),
    **{
        f"mars_td3bc_{v}": Method(
            f"MARS-TD3-BC, {what} (ablation)", MARS, "mars_td3bc", latent=v, critic=RUN_CRITIC,
            acting=SELECT, groups=(COMPARISON,),
        )
        for v, what in (
            ("no_v", "no v"), ("no_dynamics", "no dynamics"), ("plain_vae", "plain c-VAE")
        )
    },
    "act_all": Method(
        "ACT (lerobot, every interaction)", LEROBOT, "act", episodes="all", image="depth",
        groups=(COMPARISON,),
    ),
    "act_successes": Method(
        "ACT (lerobot, successes only)", LEROBOT, "act", episodes="successes", image="depth",
        groups=(COMPARISON,),
    ),
    "diffusion_successes": Method(
        "Diffusion Policy (lerobot, successes only)", LEROBOT, "diffusion",
        episodes="successes", image="depth", groups=(COMPARISON,),
    ),
    "act_successes_heightmap": Method(
        "ACT (lerobot, successes only, heightmap view)", LEROBOT, "act", episodes="successes",
        image="heightmap", groups=(COMPARISON,),
    ),
    "oracle": Method("oracle (privileged, ceiling)", SCRIPTED, "oracle", groups=(PATHS,),
                     packed=True, unseen=True),
    "heightmap_oracle": Method(
        "oracle's rule on the heightmap (the depth image's perception ceiling)", SCRIPTED,
        "heightmap_oracle", packed=True, unseen=True,
    ),
    "random_data": Method(
        "random mixed pick (recorded the data)", SCRIPTED, "random", needs="recorder",
        groups=(CHANGE, PATHS), packed=True,
    ),
    "random": Method(
        "random depth pick (floor)", SCRIPTED, "random", groups=(CHANGE, PATHS), packed=True
    ),
}  # fmt: skip
"""Every row, in the report's order: the headline and its own variants, what it must lead
(baselines, ablations, lerobot's policies), then the ceiling and the floors."""

PACKED = "_packed"
"""Suffix of a row evaluated on the packed layout instead of the pile."""
UNSEEN = "_unseen"
"""Suffix of a row evaluated on the unseen family instead of the test objects (before
:data:`PACKED`: ``oracle_unseen_packed``)."""
SPLITS = (("pile", "test"), ("packed", "test"), ("pile", "unseen"), ("packed", "unseen"))
"""Where rows are evaluated, (layout, objects), in the order the pipeline runs them."""


def split_row(method: str, layout: str, objects: str) -> str:
    """Row ``method``'s name on ``layout`` with ``objects`` (test or unseen)."""
    return method + (UNSEEN if objects == "unseen" else "") + (PACKED if layout != "pile" else "")


def split_of(method: str) -> tuple[str, str]:
    """(layout, objects) of a row's name (any interval)."""
    stem = method.split(AT, 1)[0]
    layout = "packed" if stem.endswith(PACKED) else "pile"
    return layout, "unseen" if stem.removesuffix(PACKED).endswith(UNSEEN) else "test"


PROTOCOL = "fixed16"
"""The paper's protocol (an observation every 16 waypoints, the arm parked): the interval of a
row whose name has no interval suffix."""
AT = "@"
"""A row evaluated under another interval is NAME@INTERVAL (``mars_td3bc@random16``)."""


def at(method: str, interval: str) -> str:
    """The row of ``method`` evaluated under ``interval`` (fixed16, random16, ...)."""
    return method if interval == PROTOCOL else f"{method}{AT}{interval}"


def interval_of(method: str) -> str:
    """The interval a row was evaluated under (:data:`PROTOCOL` without a suffix)."""
    return method.split(AT, 1)[1] if AT in method else PROTOCOL


def interval_parts(interval: str) -> tuple[str, int]:
    """``random16`` -> ``("random", 16)``: the kind and the length, the sort key of intervals
    (fixed before random, shorter first). The names were checked by ``IntervalConfig.parse``."""
    kind = interval.rstrip("0123456789")
    return kind, int(interval[len(kind) :])


def interval_words(interval: str) -> str:
    """``random16`` -> ``U{1..16}``, ``fixed8`` -> ``every 8 waypoints``."""
    kind, n = interval_parts(interval)
    return f"U{{1..{n}}}" if kind == "random" else f"every {n} waypoints"


def of_kind(kind: str) -> tuple[str, ...]:
    return tuple(m for m, r in METHODS.items() if r.kind == kind)


def in_group(group: str) -> tuple[str, ...]:
    return tuple(m for m, r in METHODS.items() if group in r.groups)


BASELINE_METHODS = tuple(m for m in of_kind(BASELINE) if not METHODS[m].reuses)
"""The paper's TD3-BC baselines (the policy types of ``policies.factory.BASELINES``); rows that
reuse one's folders (multistep_td3bc_select) act differently, on the same training."""
ABLATION_METHODS = tuple(m for m in of_kind(MARS) if METHODS[m].latent != "mars")
"""MARS-TD3-BC on the ablated latent spaces (same critic and selection as the headline)."""
LEROBOT_METHODS = of_kind(LEROBOT)
"""lerobot's own chunking policies, trained by lerobot-train (imitation, no critic)."""
LEROBOT_BASELINES = {m: METHODS[m] for m in LEROBOT_METHODS}
"""ReproduceConfig.lerobot_baselines' choices."""


def base(method: str) -> str:
    """The row of ``method`` (NAME for NAME_packed, NAME_unseen and NAME@INTERVAL)."""
    return method.split(AT, 1)[0].removesuffix(PACKED).removesuffix(UNSEEN)


def pile_methods(methods: dict) -> dict:
    """The rows of ``methods`` (a name -> row dict) evaluated on the pile of test objects
    under the protocol."""
    return {m: r for m, r in methods.items() if split_of(m) == ("pile", "test") and AT not in m}


def interval_methods(methods: dict, interval: str) -> dict:
    """The pile rows of ``methods`` evaluated under ``interval``, by their protocol row's name
    (``mars_td3bc@random16`` as ``mars_td3bc``); only the table's rows (not a study's)."""
    if interval == PROTOCOL:
        return pile_methods(methods)
    rows = {m.split(AT, 1)[0]: r for m, r in methods.items() if m.endswith(AT + interval)}
    return {m: r for m, r in rows.items() if m in METHODS}


def packed_methods(methods: dict) -> dict:
    """The rows of ``methods`` evaluated on the packed layout of test objects, protocol."""
    return {m: r for m, r in methods.items() if split_of(m) == ("packed", "test") and AT not in m}


def unseen_methods(methods: dict) -> dict:
    """The rows of ``methods`` evaluated on the unseen family (any layout and interval)."""
    return {m: r for m, r in methods.items() if split_of(m)[1] == "unseen"}


def diagnosed_candidates(method: str, candidates: int) -> int | None:
    """The candidates ``method``'s diagnostics rank: the run's ``candidates`` for the rows that
    act by selection, 0 for the sequence rows that act with the actor alone, None for rows not
    diagnosed (single-step policies have no interaction-level critic; a _packed row is the same
    folder as its pile row, and the held-out data have no layout; rows trained by lerobot-train,
    which trains on every round; rows not in the table)."""
    r = METHODS.get(method)
    if r is None or r.kind not in (MARS, BASELINE) or r.trainer:
        return None  # (a lerobot-trained row saw every round: the held-out ones too)
    if r.acting == SELECT:
        return candidates
    return 0 if r.sequence else None


def selected(cfg) -> list[str]:
    """The rows a reproduce-style config (``grasp_mars.experiments.reproduce.PipelineConfig``)
    runs, in table order: its variants' MARS-TD3-BC rows, its baselines, its lerobot baselines,
    the scripted rows, and the rows whose ``needs`` its flags meet."""
    from grasp_mars.experiments.stages import DEPTH_PICK, recording_policy

    def needed(r: Method) -> bool:
        if r.needs == "candidates":
            return cfg.candidates > 0 or getattr(cfg, "map_proposals", 0) > 0
        if r.needs == "recorder":
            return recording_policy(cfg) != DEPTH_PICK
        return not r.needs or bool(getattr(cfg, r.needs))

    out = []
    for m, r in METHODS.items():
        chosen = {
            SCRIPTED: r.policy != "random" or getattr(cfg, "random_rows", True),
            MARS: r.latent in cfg.variants,
            BASELINE: (r.reuses or m) in cfg.baselines,
            LEROBOT: m in cfg.lerobot_baselines,
        }[r.kind]
        if chosen and needed(r):
            out.append(m)
    return out
