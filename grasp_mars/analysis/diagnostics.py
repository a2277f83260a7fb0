"""Diagnostics of an interaction-level policy on its held-out episodes (the report's table
"Diagnostics on the held-out episodes"): does its critic rank successful grasps above failed
ones, and how far is its grasp point from the recorded picks and from the objects.

Read from the trained folder and the encoded dataset only (no simulation), so the report can
give them for every first-seed policy in seconds.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from grasp_mars.constants import GRIPPER_CLOSE_AFTER, HAND_DIM

NEAR_OBJECT_CM = 2.0
"""Recorded grasps this close (xy) to an object centre count as near it: among them a critic
cannot rank by "is there an object at all" and must read the grasp itself."""
ON_OBJECT_CM = 1.5
"""A grasp point this close (xy) to an object centre is on the object (the grasp issue's gate)."""
GRASP_WAYPOINT = GRIPPER_CLOSE_AFTER  # the gripper schedule's grasp waypoint
"""The waypoint the gripper closes after (the pick point of the 4-phase sequences)."""


def auc(scores: np.ndarray, positive: np.ndarray) -> float:
    """Probability that a random positive scores above a random negative (ties count half).

    NaN when one class is empty; ValueError on NaN or infinite scores (a diverged critic: its
    ranks would be meaningless), on labels other than 0/1 (NaN included) and on mismatched
    lengths."""
    from scipy.stats import rankdata

    scores = np.asarray(scores, dtype=np.float64).reshape(-1)
    labels = np.asarray(positive).reshape(-1)
    if scores.shape != labels.shape:
        raise ValueError(f"auc: {len(scores)} scores but {len(labels)} labels")
    bad = int((~np.isfinite(scores)).sum())
    if bad:
        raise ValueError(f"auc: {bad} of {len(scores)} scores are NaN or infinite")
    if labels.dtype != bool and not np.isin(labels, (0, 1)).all():
        raise ValueError("auc: labels must be 0/1 or booleans (got NaN or other values)")
    pos = labels.astype(bool)
    n_pos, n_neg = int(pos.sum()), int((~pos).sum())
    if n_pos == 0 or n_neg == 0:
        return float("nan")
    ranks = rankdata(scores)
    return float((ranks[pos].sum() - n_pos * (n_pos + 1) / 2) / (n_pos * n_neg))


def policy_diagnostics(
    policy_dir: str | Path, encoded_root: str | Path, candidates: int | None = None
) -> dict:
    """For a mars_td3bc or multistep_td3bc folder, on its held-out episodes' interactions:

    * ``critic_auc``: does min(Q1, Q2) of the recorded sequence rank successful grasps above
      failed ones (0.5 = no better than chance);
    * ``grasp_point_error_cm``: distance from the policy's grasp waypoint to the recorded one,
      over successful recorded interactions (the data's own good picks for that scene);
    * ``critic_advantage_auc``: the same for Q of the recorded sequence minus the mean Q of 16
      other recorded sequences in the same state (the action's value, the state's removed);
    * ``nearest_object_xy_cm``: xy distance from the grasp waypoint to the nearest object on
      the table (``privileged.objects``), for the policy, the recorded
      picks and a constant mean pick;
    * ``decoder_state_sensitivity_cm`` (mars_td3bc): how far the decoded grasp point moves when
      the actor's latents are decoded in shuffled states (0 = the decoder ignores the scene),
      and ``nearest_object_xy_cm["prior_samples"]``: the nearest-object distance of latents
      drawn from MARS's prior N(0, I);
    * ``actor_saturated``: share of actor outputs with |a| > 0.99 (pressed against its bounds);
    * ``bc_target_clipped`` (mars_td3bc): share of the data's encoded (z, v) outside the MARS
      bounds before clipping;
    * ``gates``, the grasp issue's held-out gates: ``critic_auc``; ``critic_auc_near_object``,
      the same over the interactions whose recorded grasp point lies within NEAR_OBJECT_CM
      (xy) of an object centre (easy misses on the empty table cannot inflate it);
      ``policy_within_1_5cm``, the share of the executed grasp points (after candidate
      selection) within ON_OBJECT_CM of an object centre; with ``candidates`` K > 0 (the
      folder's own by default), ``candidates_within_1_5cm`` over all K + 1 candidates and
      ``candidate_ranking_auc``, how well min(Q1, Q2) tells the candidates on an object from
      the others; for a grasp-map critic ``grasp_value_auc`` (and ``_near_object``): the value
      map's reading (the local term) at the grasp each recorded sequence executed, over the
      held-out grasp attempts (``grasp_attempts``), and ``critic_auc_at_executed_grasps``, the
      whole critic there (no MARS decoding of the recorded sequence involved)."""
    import torch

    from grasp_mars.data import features as F
    from grasp_mars.perception.probe import objects_xy

    policy, chunks, cols, states, val, s = _held_out(policy_dir, encoded_root)
    success = chunks.success[val]
    out: dict = {"held_out_interactions": int(len(val))}
    gen = torch.Generator().manual_seed(0)
    with torch.no_grad():
        s_n = policy.normalize_state(s)
        q = _critic_ranking(policy, chunks, states, val, s_n, gen, out)
        a = policy.actor(s_n)
        out["actor_saturated"] = float((a.abs() > 0.99).float().mean())
        seq = policy.actions_to_sequence(s, a).clamp(-1, 1).numpy()
        k = int(getattr(policy.config, "candidates", 0) if candidates is None else candidates)
        executed, cand_points, cand_q = (seq, None, None)
        if k > 0:  # what the policy chooses among, and what it executes
            executed, cand_points, cand_q = _candidates(policy, s, s_n, a, k)
        prior = _decoder_checks(policy, s, a, seq, gen, out) if policy.head.needs_mars else None
    mine, recorded, centre = _grasp_point_errors(chunks, val, seq, out)
    objs = objects_xy(cols[F.OBJECTS][chunks.start[val]], max_z_m=0.12)
    out["gates"] = _gates(out["critic_auc"], q, success, objs, recorded, executed, cand_points,
                          cand_q)  # fmt: skip
    grasp = _grasp_values(policy, chunks, states, val, s_n)
    if grasp is not None:  # the grasp-map critic at the grasps the data executed
        local, full, grasps = grasp
        near = (dist_cm(recorded, objs) < NEAR_OBJECT_CM) & grasps
        out["gates"]["grasp_value_auc"] = auc(local[grasps], success[grasps])
        out["gates"]["grasp_value_auc_near_object"] = auc(local[near], success[near])
        out["gates"]["grasp_attempts"] = int(grasps.sum())
        out["critic_auc_at_executed_grasps"] = auc(full[grasps], success[grasps])
    out["nearest_object_xy_cm"] = {
        "policy": _nearest(mine, objs),
        "recorded": _nearest(recorded, objs),
        "constant": _nearest(np.broadcast_to(centre, mine.shape), objs),
    }
    if prior is not None:
        out["nearest_object_xy_cm"]["prior_samples"] = _nearest(prior, objs)
    out["held_out_success_rate"] = float(success.astype(bool).mean())
    return out


def _held_out(policy_dir, encoded_root):
    """The policy (eval mode), the encoded dataset's chunks and columns, its states as float32,
    the held-out chunk indices (the policy's own validation split) and their policy states."""
    import torch

    from grasp_mars.data import features as F
    from grasp_mars.data.chunks import input_states, load_chunks, split_by_episode
    from grasp_mars.policies.factory import load_pretrained
    from grasp_mars.training.td3bc import policy_states

    policy = load_pretrained(policy_dir).eval()
    if policy.config.transition != "interaction" or not policy.head.whole_sequence:
        raise ValueError(f"{policy_dir}: diagnostics need an interaction-level sequence policy")
    robot = bool(policy.config.robot_state)
    keys = (F.ENV_STATE, F.OBJECTS) + ((F.STATE,) if robot else ())
    chunks, cols = load_chunks(encoded_root, keys)
    states = input_states(cols, robot, policy.config.reads_yaw)
    train_cfg = json.loads((Path(policy_dir) / "train_config.json").read_text())
    _, val = split_by_episode(chunks.episode, float(train_cfg.get("val_fraction", 0.1)))
    s = torch.as_tensor(policy_states(policy, encoded_root, states, chunks.start[val]))
    return policy, chunks, cols, states, val, s


def _critic_ranking(policy, chunks, states, val, s_n, gen, out: dict) -> np.ndarray:
    """The critic's AUC on the recorded sequences, and its advantage AUC (the mean Q of 16
    other recorded sequences in the same state subtracted), into ``out``; returns the Q."""
    import torch

    from grasp_mars.policies.td3bc.core import min_q

    target, _ = policy.head.targets(chunks, states, val, clip=False)
    if policy.head.needs_mars:
        out["bc_target_clipped"] = float((np.abs(target) > 1).mean())
    data_action = torch.as_tensor(np.clip(target, -1, 1), dtype=torch.float32)
    q = min_q(policy.critic(s_n, data_action))[:, 0].numpy()
    out["critic_auc"] = auc(q, chunks.success[val])
    others = []
    for _ in range(16):
        perm = torch.randperm(len(val), generator=gen)
        others.append(min_q(policy.critic(s_n, data_action[perm]))[:, 0])
    adv = q - torch.stack(others).mean(0).numpy()
    out["critic_advantage_auc"] = auc(adv, chunks.success[val])
    return q


def _grasp_values(policy, chunks, states, val, s_n):
    """A grasp-map critic at the grasp each held-out recorded sequence executed (where its
    gripper first closed, :meth:`GraspMapCritic.executed`): the grasp value itself (the min
    over the heads of the local term, the value map's reading), the whole critic's min(Q1, Q2)
    there, and which sequences grasp at all (a plan that never closes is no grasp attempt),
    each ``(len(val),)``; None for other critics. No MARS decoding of the recorded sequence is
    involved, unlike ``critic_auc``."""
    import torch

    from grasp_mars.policies.td3bc.core import min_q

    critic = policy.critic
    if not hasattr(critic, "executed"):
        return None
    target, _ = policy.head.targets(chunks, states, val)
    action = torch.as_tensor(target, dtype=torch.float32)
    poses, gates = policy.executed_grasps(chunks.subset(val), states)
    grasps = np.ones(len(val), bool) if gates is None else gates[:, 0].numpy() > 0
    with torch.no_grad():
        with critic.executed(action, poses, gates):
            full = min_q(critic(s_n, action))[:, 0].numpy()
        terms = critic._local_terms(critic.split(s_n)[1], poses[:, None])
        local = min_q(terms(i) for i in range(1, critic.heads + 1))[:, 0].numpy()
    return local, full, grasps


def _candidates(policy, s, s_n, a, k: int):
    """What the policy chooses among (K + 1 candidates' grasp points, their Q) and what it
    executes (the best one's sequence)."""
    import torch

    from grasp_mars.control.action_space import normalised_to_world

    policy.reseed_candidates(0)
    cand, cand_q = policy.candidates(s_n, a, k)
    best = cand[torch.arange(len(cand)), cand_q.argmax(1)]
    executed = policy.actions_to_sequence(s, best).clamp(-1, 1).numpy()
    flat = policy.actions_to_sequence(
        s.repeat_interleave(k + 1, 0), cand.reshape(-1, cand.shape[-1])
    )
    points = normalised_to_world(flat.clamp(-1, 1).numpy()[:, GRASP_WAYPOINT, :3])
    return executed, points.reshape(len(s), k + 1, 3), cand_q.numpy()


def _decoder_checks(policy, s, a, seq, gen, out: dict) -> np.ndarray:
    """Does MARS's decoder read the scene (the actor's latents decoded in shuffled states,
    into ``out``)? Returns the grasp points of latents drawn from its prior."""
    import torch

    from grasp_mars.control.action_space import normalised_to_world

    mars = policy.mars
    perm = torch.randperm(len(s), generator=gen)
    shuffled = policy.actions_to_sequence(s[perm], a).clamp(-1, 1).numpy()
    moved = normalised_to_world(shuffled[:, GRASP_WAYPOINT, :3]) - normalised_to_world(
        seq[:, GRASP_WAYPOINT, :3]
    )
    out["decoder_state_sensitivity_cm"] = float(np.linalg.norm(moved, axis=1).mean() * 100)
    z = torch.randn(len(s), a.shape[1] - 1, generator=gen)
    v = mars.scale_from_unit(a[:, -1]) if mars.config.use_scale else None
    u_hat, _ = mars.decode_latent(s[:, : policy.config.input_dim], z, v)
    return normalised_to_world(u_hat.clamp(-1, 1).numpy()[:, GRASP_WAYPOINT, :3])


def _ok_mean(x: np.ndarray, ok: np.ndarray) -> float:
    return float(x[ok].mean()) if ok.any() else float("nan")


def _grasp_point_errors(chunks, val, seq, out: dict):
    """The policy's grasp point against the recorded one over recorded successes (and a
    constant mean pick's), into ``out``; returns (policy's, recorded, the mean pick)."""
    from grasp_mars.control.action_space import normalised_to_world

    ok = chunks.success[val].astype(bool)
    mine = normalised_to_world(seq[:, GRASP_WAYPOINT, :3])
    recorded = normalised_to_world(chunks.actions[val, GRASP_WAYPOINT])
    out["grasp_point_error_cm"] = _ok_mean(np.linalg.norm(mine - recorded, axis=1) * 100, ok)
    xy = np.linalg.norm((mine - recorded)[:, :2], axis=1) * 100
    out["grasp_point_xy_error_cm"] = _ok_mean(xy, ok)
    train = np.setdiff1d(np.arange(len(chunks)), val)
    centre = normalised_to_world(chunks.actions[train, GRASP_WAYPOINT]).mean(0)
    const = np.linalg.norm(recorded - centre, axis=1) * 100
    out["grasp_point_error_constant_cm"] = _ok_mean(const, ok)
    return mine, recorded, centre


def dist_cm(points: np.ndarray, objs) -> np.ndarray:
    """Per held-out interaction, xy distance (cm) to the nearest object (NaN: none)."""
    pairs = zip(points, objs, strict=True)
    return np.array(
        [np.linalg.norm(o - p[:2], axis=1).min() * 100 if len(o) else np.nan for p, o in pairs]
    )


def _nearest(points: np.ndarray, objs) -> float:
    d = dist_cm(points, objs)
    return float(np.nanmean(d)) if np.isfinite(d).any() else float("nan")


def _gates(critic_auc, q, success, objs, recorded, executed, cand_points, cand_q) -> dict:
    """The grasp issue's held-out gates (see :func:`policy_diagnostics`)."""
    from grasp_mars.control.action_space import normalised_to_world

    near = dist_cm(recorded, objs) < NEAR_OBJECT_CM
    executed_points = normalised_to_world(executed[:, GRASP_WAYPOINT, :3])
    gates = {
        "critic_auc": critic_auc,
        "critic_auc_near_object": auc(q[near], success[near]),
        "near_object_interactions": int(near.sum()),
        "policy_within_1_5cm": float(np.mean(dist_cm(executed_points, objs) < ON_OBJECT_CM)),
    }
    if cand_points is not None:
        d_c = np.stack([dist_cm(cand_points[:, j], objs) for j in range(cand_points.shape[1])], 1)
        on = d_c < ON_OBJECT_CM
        gates["candidates_within_1_5cm"] = float(on.mean())
        gates["candidate_ranking_auc"] = auc(cand_q.reshape(-1), on.reshape(-1))
    return gates


def single_step_diagnostics(policy_dir: str | Path, encoded_root: str | Path) -> dict:
    """For a single-step TD3-BC folder that outputs the gripper command (``--policy.gripper``),
    on the decisions of its held-out episodes (its own validation split; a decision is a frame
    for vanilla and dense TD3-BC, an interaction's first waypoint for frameskip): does its
    actor close the gripper where the recording did, and does it aim where the recording aimed.

    * ``grasp_moments``: the decisions where the recorded command closes while the gripper
      (the robot's state) is still open: where a single-step policy must decide to close;
      ``recorded_close_share``: their share of the open-gripper decisions;
    * ``close_at_grasp``: share of those where the actor commands closed;
    * ``false_close``: share of the other open-gripper decisions where it commands closed;
    * ``keep_closed``: share of the decisions with the gripper closed and the recording
      keeping it closed where the actor keeps it closed too;
    * ``target_error_cm`` / ``target_error_at_grasp_cm``: median distance from the actor's hand
      target to the recorded one, over every held-out decision / over the grasp moments;
    * ``target_step_cm``: median distance from the hand to the recorded target (how far one
      recorded waypoint moves the hand)."""
    import torch

    from grasp_mars.control.action_space import normalised_to_world
    from grasp_mars.data import features as F
    from grasp_mars.data.chunks import input_states, load_chunks, split_by_episode
    from grasp_mars.policies.factory import load_pretrained
    from grasp_mars.policies.td3bc.modeling_td3bc import OPEN_WIDTH_M

    policy = load_pretrained(policy_dir).eval()
    if policy.head.whole_sequence:
        raise ValueError(f"{policy_dir}: single-step diagnostics need a single-step policy")
    if not policy.config.gripper:
        raise ValueError(f"{policy_dir}: the policy does not output the gripper command")
    keys = (F.ENV_STATE, F.STATE)
    chunks, cols = load_chunks(encoded_root, keys, policy.config.segments)
    if policy.config.transition == "frame":  # every executed waypoint, its own action
        frames = np.arange(len(cols[F.STATE]))
        episodes, rec = cols["episode_index"].reshape(-1), cols[F.ACTION]
    else:  # every interaction, its first executed waypoint (the head's BC target)
        frames, episodes = chunks.start, chunks.episode
        rec = policy.head.targets(chunks, None)[0]
    train_cfg = json.loads((Path(policy_dir) / "train_config.json").read_text())
    _, val = split_by_episode(episodes, float(train_cfg.get("val_fraction", 0.1)))
    if not len(val):
        raise ValueError(f"{policy_dir}: no held-out episodes in {encoded_root}")
    states = input_states(
        {k: cols[k][frames[val]] for k in keys}, policy.config.robot_state, policy.config.reads_yaw
    )
    with torch.no_grad():
        a = policy.actor(policy.normalize_state(torch.as_tensor(states))).numpy()
    a, rec = a.astype(np.float64), np.asarray(rec, dtype=np.float64)[val]
    robot_state = cols[F.STATE][frames[val]].astype(np.float64).reshape(len(val), -1)
    opened = robot_state[:, -1] >= OPEN_WIDTH_M
    rec_closed, mine_closed = rec[:, -1] > 0, a[:, -1] > 0
    moment = opened & rec_closed
    holding = ~opened & rec_closed
    target = normalised_to_world(rec[:, :HAND_DIM])
    err = np.linalg.norm(normalised_to_world(a[:, :HAND_DIM]) - target, axis=1) * 100
    step = np.linalg.norm(target - robot_state[:, :HAND_DIM], axis=1) * 100
    med = lambda x: float(np.median(x)) if len(x) else float("nan")  # noqa: E731
    return {
        "held_out_decisions": int(len(val)),
        "grasp_moments": int(moment.sum()),
        "recorded_close_share": _ok_mean(moment.astype(float), opened),
        "close_at_grasp": _ok_mean(mine_closed.astype(float), moment),
        "false_close": _ok_mean(mine_closed.astype(float), opened & ~moment),
        "keep_closed": _ok_mean(mine_closed.astype(float), holding),
        "target_error_cm": med(err),
        "target_error_at_grasp_cm": med(err[moment]),
        "target_step_cm": med(step),
    }
