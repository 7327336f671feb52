"""CurriculumCallback inside real SB3 learners, on a tiny env with scripted success."""

from __future__ import annotations

import copy
import json

import gymnasium as gym
import numpy as np
import pytest
import torch
from stable_baselines3 import DQN, PPO
from stable_baselines3.common.logger import KVWriter, Logger
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnvWrapper, VecNormalize

from sb3_cl_callbacks import (
    STATE_FILE,
    CurriculumCallback,
    CurriculumSchedule,
    LinearRampSchedule,
    evaluate_success_rate,
    find_level_holders,
    group_rows,
    load_vecnormalize,
    run_episodes,
    vecnormalize_path,
)

E = 16  # eval_freq in callback calls; n_envs is 1, so also in timesteps
BUDGET = 10_000  # never reached: the curriculum stops learning first


class CountingEnv(gym.Env):
    """Episodes of ``length`` steps; observation is a random number, any action is fine."""

    observation_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)
    action_space = gym.spaces.Discrete(2)

    def __init__(self, length: int = 1):
        self.length = length
        self.t = 0

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t = 0
        return self.np_random.uniform(-1, 1, (1,)).astype(np.float32), {}

    def step(self, action):
        self.t += 1
        obs = self.np_random.uniform(-1, 1, (1,)).astype(np.float32)
        return obs, float(action), self.t >= self.length, False, {}


class RecordingNoise(VecEnvWrapper):
    """Holds a noise level for ``noise_kind``, records the level seen at every step.

    With ``pass_below`` set, an ending episode succeeds iff ``std <= pass_below``.
    """

    def __init__(self, venv, noise_kind: str, pass_below: float | None = None):
        super().__init__(venv)
        self.noise_kind = noise_kind
        self.std = -1.0  # the callback must set it before the first step
        self.pass_below = pass_below
        self.seen: list[float] = []

    def reset(self):
        return self.venv.reset()

    def step_wait(self):
        obs, rewards, dones, infos = self.venv.step_wait()
        self.seen.append(self.std)
        if self.pass_below is not None:
            for i in np.flatnonzero(dones):
                infos[i]["is_success"] = self.std <= self.pass_below
        return obs, rewards, dones, infos


def make_venv(*kinds: str, n_envs: int = 1, length: int = 1, pass_below=None):
    """A DummyVecEnv wrapped in one RecordingNoise per kind (first kind outermost)."""
    env = DummyVecEnv([lambda: CountingEnv(length)] * n_envs)
    for kind in reversed(kinds):
        env = RecordingNoise(env, kind, pass_below)
    return env


def holder(env, kind):
    (found,) = find_level_holders(env, kind)
    return found


class ScriptedEval:
    """evaluate_fn: success 1.0 iff every eval-env level is <= its bound; records each call."""

    def __init__(self, eval_env, **bounds: float):
        self.holders = {kind: holder(eval_env, kind) for kind in bounds}
        self.bounds = bounds
        self.calls: list[tuple] = []
        self.params: list[dict] = []

    def __call__(self, model, eval_env, n_episodes, deterministic):
        levels = tuple(self.holders[k].std for k in self.bounds)
        self.calls.append((*levels, n_episodes))
        self.params.append(copy.deepcopy(model.policy.state_dict()))
        return float(all(lv <= self.bounds[k] for k, lv in zip(self.bounds, levels, strict=True)))


class Capture(KVWriter):
    def __init__(self):
        self.dumps: list[dict] = []

    def write(self, key_values, key_excluded, step=0):
        self.dumps.append(dict(key_values, step=step))


def make_model(algo, env, seed=0):
    if algo is PPO:
        return PPO(
            "MlpPolicy",
            env,
            n_steps=E,
            batch_size=E,
            n_epochs=1,
            seed=seed,
            policy_kwargs=dict(net_arch=[8]),
        )
    return DQN(
        "MlpPolicy",
        env,
        learning_starts=4,
        buffer_size=200,
        batch_size=8,
        train_freq=4,
        target_update_interval=8,
        seed=seed,
        policy_kwargs=dict(net_arch=[8]),
    )


def same_params(a: dict, b: dict) -> bool:
    return a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)


ALGOS = pytest.mark.parametrize("algo", [PPO, DQN], ids=["PPO", "DQN"])


@ALGOS
def test_training_and_eval_envs_follow_the_schedule(algo, tmp_path):
    env, eval_env = make_venv("obs"), make_venv("obs")
    evaluate = ScriptedEval(eval_env, obs=0.2)
    model = make_model(algo, env)
    capture = Capture()
    model.set_logger(Logger(folder=None, output_formats=[capture]))
    callback = CurriculumCallback(
        eval_env,
        {"obs": {"step": 0.1}},
        eval_freq=E,
        n_eval_episodes=3,
        patience=2,
        evaluate_fn=evaluate,
        save_path=tmp_path,
    )
    model.learn(BUDGET, callback=callback)

    # Levels 0, 0.1, 0.2 mastered at the first try; 0.3 fails twice and saturates.
    assert holder(env, "obs").seen == [0.0] * E + [0.1] * E + [0.2] * E + [0.3] * 2 * E
    assert evaluate.calls == [(0.0, 3), (0.1, 3), (0.2, 3), (0.3, 3), (0.3, 3)]
    assert model.num_timesteps == 5 * E  # learn() returned early
    assert callback.done and callback.mastered == {"obs": 0.2} and callback.levels == {"obs": 0.2}
    assert holder(env, "obs").std == holder(eval_env, "obs").std == 0.2
    assert [e["event"] for e in callback.history][-3:] == ["not_mastered", "saturated", "done"]

    # The model that mastered 0.2 is back, not the one trained at 0.3.
    mastered_file = tmp_path / "mastered_obs-0.2.zip"
    mastered_params = algo.load(mastered_file).policy.state_dict()
    assert same_params(model.policy.state_dict(), mastered_params)
    assert not same_params(model.policy.state_dict(), evaluate.params[-1])

    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "curriculum_state.json",
        "latest_model.zip",
        "mastered_obs-0.0.zip",
        "mastered_obs-0.1.zip",
        "mastered_obs-0.2.zip",
    ]
    state = json.loads((tmp_path / STATE_FILE).read_text())
    assert state["schedule"] == callback.schedule.to_dict()
    assert state["num_timesteps"] == 5 * E and state["n_evaluations"] == 5
    assert state["last_model_path"] == str(mastered_file)
    assert state["latest_model_path"] == str(tmp_path / "latest_model.zip")
    assert state["skip_ahead_jumps"] == 0

    logged = [d for d in capture.dumps if "curriculum/stage" in d]
    assert [d["curriculum/level/obs"] for d in logged] == [0.1, 0.2, 0.3, 0.3, 0.2]
    assert [d["curriculum/mastered/obs"] for d in logged] == [0.0, 0.1, 0.2, 0.2, 0.2]
    assert [d["curriculum/success_rate"] for d in logged] == [1.0, 1.0, 1.0, 0.0, 0.0]
    assert [d["curriculum/stage"] for d in logged] == [1, 2, 3, 3, 3]
    assert [d["step"] for d in logged] == [E, 2 * E, 3 * E, 4 * E, 5 * E]


def test_vecnormalize_statistics_go_with_every_checkpoint_and_restore(tmp_path):
    env = VecNormalize(make_venv("obs"), norm_reward=False)
    eval_env = VecNormalize(make_venv("obs"), training=False, norm_reward=False)
    evaluate = ScriptedEval(eval_env, obs=0.1)
    counts = []  # (training, eval) statistics count at each evaluation

    def evaluate_fn(model, venv, n, det):
        counts.append((env.obs_rms.count, venv.obs_rms.count))
        return evaluate(model, venv, n, det)

    def curriculum(eval_env, **kwargs):  # the same curriculum for the run and its resume
        return CurriculumCallback(
            eval_env,
            {"obs": {"step": 0.1}},
            eval_freq=E,
            n_eval_episodes=2,
            patience=2,
            evaluate_fn=evaluate_fn,
            save_path=tmp_path,
            **kwargs,
        )

    model = make_model(PPO, env)
    callback = curriculum(eval_env)
    model.learn(BUDGET, callback=callback)
    assert callback.mastered == {"obs": 0.1}
    # the eval env normalised with the training statistics at every evaluation
    assert counts and all(a == b for a, b in counts), counts
    for name in ("mastered_obs-0.0", "mastered_obs-0.1", "latest_model"):
        assert vecnormalize_path(tmp_path / f"{name}.zip").is_file(), name
    assert not list(tmp_path.glob("*.pkl"))  # statistics are plain arrays, never a pickle
    saved = load_vecnormalize(
        tmp_path / "mastered_obs-0.1_vecnormalize.npz",
        VecNormalize(make_venv("obs"), norm_reward=False),
    )
    # training at 0.2 moved the statistics on; saturation put the mastered ones back
    assert counts[-1][0] > saved.obs_rms.count
    assert env.obs_rms.count == saved.obs_rms.count
    np.testing.assert_array_equal(env.obs_rms.mean, saved.obs_rms.mean)

    # after a resume the statistics come back from the checkpoint's file
    fresh = VecNormalize(make_venv("obs"), norm_reward=False)
    again = curriculum(make_venv("obs"), resume=True)
    again.init_callback(make_model(PPO, fresh))
    assert again.restore_mastered()
    assert fresh.obs_rms.count == saved.obs_rms.count


@ALGOS
def test_skip_ahead_probes_on_the_eval_env_only(algo):
    env, eval_env = make_venv("obs"), make_venv("obs")
    evaluate = ScriptedEval(eval_env, obs=0.3)
    callback = CurriculumCallback(
        eval_env,
        {"obs": {"step": 0.1}},
        eval_freq=E,
        n_eval_episodes=5,
        probe_episodes=7,
        skip_ahead=True,
        patience=2,
        evaluate_fn=evaluate,
    )
    model = make_model(algo, env)
    model.learn(BUDGET, callback=callback)
    assert evaluate.calls == [
        (0.0, 5),
        (0.1, 7),
        (0.2, 7),
        (0.3, 7),
        (0.4, 7),
        (0.4, 5),
        (0.4, 5),
    ]
    assert holder(env, "obs").seen == [0.0] * E + [0.4] * 2 * E  # probes never trained
    assert callback.skip_ahead_jumps == 3
    assert callback.mastered == {"obs": 0.3}
    assert model.num_timesteps == 3 * E


def test_reward_never_probes_and_kinds_alternate_over_a_wrapper_chain(tmp_path):
    env = make_venv("reward", "obs", "action")
    eval_env = make_venv("obs", "action")  # no reward noise at evaluation
    evaluate = ScriptedEval(eval_env, obs=0.1, action=0.1)
    kinds = {
        "reward": {"step": 1.0, "limit": 1.0, "skip_ahead": False},  # the caller says so
        "obs": {"step": 0.1, "skip_ahead": False},
        "action": {"step": 0.1, "skip_ahead": False},
    }
    callback = CurriculumCallback(
        eval_env,
        kinds,
        eval_freq=E,
        patience=1,
        skip_ahead=True,  # on, yet no kind of this curriculum may probe
        evaluate_fn=evaluate,
        save_path=tmp_path,
    )
    make_model(PPO, env).learn(BUDGET, callback=callback)
    # (obs, action) at each evaluation: stage 0; reward 1; obs 0.1; action 0.1; reward at its
    # limit, so obs 0.2 (fails, back to 0.1); action 0.2 (fails); done.
    assert [c[:2] for c in evaluate.calls] == [
        (0.0, 0.0),
        (0.0, 0.0),
        (0.1, 0.0),
        (0.1, 0.1),
        (0.2, 0.1),
        (0.1, 0.2),
    ]
    assert holder(env, "reward").seen == [0.0] * E + [1.0] * 5 * E
    assert holder(env, "obs").seen == [0.0] * 2 * E + [0.1] * 2 * E + [0.2] * E + [0.1] * E
    assert holder(env, "action").seen == [0.0] * 3 * E + [0.1] * 2 * E + [0.2] * E
    assert callback.mastered == {"reward": 1.0, "obs": 0.1, "action": 0.1}
    assert (tmp_path / "mastered_reward-1.0_obs-0.1_action-0.1.zip").exists()
    assert not [e for e in callback.history if e["event"].startswith("probe")]


KNOB_CALLS: list[float] = []


def set_knob(level: float) -> None:
    KNOB_CALLS.append(level)


@pytest.mark.parametrize("setter", [set_knob, f"{__name__}:set_knob", f"{__name__}.set_knob"])
def test_setter_drives_a_kind_without_wrapper(setter):
    KNOB_CALLS.clear()
    env, eval_env = make_venv("obs"), make_venv("obs")
    evaluate = ScriptedEval(eval_env, obs=0.0)
    kinds = {"obs": {"step": 0.1}, "knob": {"step": 2.0, "limit": 4.0, "setter": setter}}
    callback = CurriculumCallback(
        eval_env, kinds, eval_freq=E, patience=1, skip_ahead=True, evaluate_fn=evaluate
    )
    make_model(PPO, env).learn(BUDGET, callback=callback)
    # Training start; after stage 0 the obs probe (knob still 0) fails, knob probes 2.0 and
    # 4.0 pass, levels are set (4.0); obs 0.1 fails and saturates (4.0); knob is at its limit.
    assert KNOB_CALLS == [0.0, 0.0, 2.0, 4.0, 4.0, 4.0]
    assert callback.mastered == {"obs": 0.0, "knob": 4.0}
    assert [e["event"] for e in callback.history] == [
        "mastered",
        "probe_failed",
        "probe_passed",
        "probe_passed",
        "raised",
        "not_mastered",
        "saturated",
        "limit",
        "done",
    ]


def test_missing_wrapper_raises_at_training_start():
    env, eval_env = make_venv("obs"), make_venv("obs")
    callback = CurriculumCallback(
        eval_env, {"obs": {"step": 0.1}, "action": {"step": 0.1}}, evaluate_fn=lambda *a: 1.0
    )
    with pytest.raises(ValueError, match=r"kind\(s\) \['action'\].*noise_kind == 'action'"):
        make_model(PPO, env).learn(BUDGET, callback=callback)


def test_bad_setter_and_arguments_raise():
    eval_env = make_venv("obs")
    with pytest.raises(ValueError, match="no_such_module_xyz"):
        CurriculumCallback(eval_env, {"obs": {"step": 0.1, "setter": "no_such_module_xyz:f"}})
    with pytest.raises(ValueError, match="'stepp'.*did you mean 'step'"):
        CurriculumCallback(eval_env, {"obs": {"stepp": 0.1}})
    with pytest.raises(ValueError, match="`eval_freq` must be an integer >= 1, got 0"):
        CurriculumCallback(eval_env, {"obs": {"step": 0.1}}, eval_freq=0)
    with pytest.raises(ValueError, match="save_path"):
        CurriculumCallback(eval_env, {"obs": {"step": 0.1}}, resume=True)


def test_default_evaluation_counts_is_success_of_whole_episodes():
    env = make_venv("obs")
    eval_env = make_venv("obs", n_envs=2, length=3, pass_below=0.15)
    callback = CurriculumCallback(
        eval_env, {"obs": {"step": 0.1}}, eval_freq=E, n_eval_episodes=4, patience=1
    )
    model = make_model(PPO, env)
    model.learn(BUDGET, callback=callback)
    assert holder(env, "obs").seen == [0.0] * E + [0.1] * E + [0.2] * E
    # 4 episodes of 3 steps on 2 sub-envs: 6 vector steps per evaluation.
    assert holder(eval_env, "obs").seen == [0.0] * 6 + [0.1] * 6 + [0.2] * 6
    assert callback.mastered == {"obs": 0.1}
    evaluations = [e for e in callback.history if e["event"] in ("mastered", "not_mastered")]
    assert [e["success"] for e in evaluations] == [1.0, 1.0, 0.0]


def test_evaluate_success_rate_mixes_and_requires_is_success():
    model = make_model(PPO, make_venv("obs"))
    eval_env = make_venv("obs", n_envs=2, length=2, pass_below=0.5)
    holder(eval_env, "obs").std = 0.0
    assert evaluate_success_rate(model, eval_env, 5, True) == 1.0
    assert len(holder(eval_env, "obs").seen) == 6  # sub-env 1 needs 3 episodes of 2 steps
    holder(eval_env, "obs").std = 1.0
    assert evaluate_success_rate(model, eval_env, 5, True) == 0.0
    with pytest.raises(ValueError, match=r"without info\['is_success'\]"):
        evaluate_success_rate(model, make_venv("obs"), 3, True)


def test_the_default_evaluation_counts_a_game_episode_once_not_once_per_agent():
    """Sub-envs that are the agents of game copies (``copy_index``) are one group each copy:
    4 episodes of 2 copies of 3 agents are 2 game episodes per copy, 16 steps of 8."""
    import sb3_robust_cl

    class StandStill:
        steps = 0

        def predict(self, obs, state=None, episode_start=None, deterministic=True):
            StandStill.steps += 1
            return np.zeros(len(obs), dtype=int), None

    venv = sb3_robust_cl.make_vec_env("simple_spread_v3", 2, seed=0, max_cycles=8)
    assert venv.num_envs == 6
    rate = evaluate_success_rate(StandStill(), venv, 4, True)
    assert StandStill.steps == 16 and 0.0 <= rate <= 1.0
    seen = []
    run_episodes(StandStill(), venv, 5, lambda *episode: seen.append(episode[:2]))
    assert sorted(seen) == [(0, 0), (0, 0), (1, 3), (1, 3), (1, 3)]  # copy, its first agent


def test_groups_are_game_copies_or_single_sub_envs_and_can_keep_some_agents():
    import sb3_robust_cl
    from sb3_robust_cl.run.episodes import good_agent_rows

    venv = sb3_robust_cl.make_vec_env("simple_adversary_v3", 2, seed=0)  # adversary, 2 good
    assert [list(rows) for rows in group_rows(venv)] == [[0, 1, 2], [3, 4, 5]]
    good = good_agent_rows(venv)
    assert [list(rows) for rows in group_rows(venv, among=good)] == [[1, 2], [4, 5]]
    plain = DummyVecEnv([lambda: gym.make("CartPole-v1")] * 3)  # no copy_index: one each
    assert [list(rows) for rows in group_rows(plain)] == [[0], [1], [2]]


@ALGOS
def test_resume_continues_an_interrupted_run_identically(algo, tmp_path):
    kinds = {"obs": {"step": 0.1}}
    common = dict(eval_freq=E, n_eval_episodes=3, patience=3)

    # Uninterrupted: 0, 0.1, 0.2 mastered; 0.3 fails 3 times; done after 6 evaluations.
    env, eval_env = make_venv("obs"), make_venv("obs")
    full = CurriculumCallback(
        eval_env,
        kinds,
        evaluate_fn=ScriptedEval(eval_env, obs=0.2),
        save_path=tmp_path / "a",
        **common,
    )
    make_model(algo, env).learn(BUDGET, callback=full)
    assert full.done and full.schedule.stage == 3

    # Interrupted after 4 evaluations (one failure at 0.3), then resumed in a new process-like
    # setting: new envs, a model loaded from the latest checkpoint, a new callback.
    run = tmp_path / "b"
    env, eval_env = make_venv("obs"), make_venv("obs")
    first = CurriculumCallback(
        eval_env, kinds, evaluate_fn=ScriptedEval(eval_env, obs=0.2), save_path=run, **common
    )
    make_model(algo, env).learn(4 * E, callback=first)
    assert not first.done and first.levels == {"obs": 0.3}
    state = CurriculumCallback.load_state(run)
    assert state["n_evaluations"] == 4 and state["schedule"]["state"]["evals_at_level"] == 1

    env, eval_env = make_venv("obs"), make_venv("obs")
    model = algo.load(state["latest_model_path"], env=env)
    assert model.num_timesteps == 4 * E
    second = CurriculumCallback(
        eval_env,
        kinds,
        evaluate_fn=ScriptedEval(eval_env, obs=0.2),
        save_path=run,
        resume=True,
        **common,
    )
    assert second.resumed and second.levels == {"obs": 0.3}
    model.learn(BUDGET, callback=second, reset_num_timesteps=False)

    assert holder(env, "obs").seen == [0.3] * 2 * E  # two more failures, not three
    assert second.history == full.history
    assert second.schedule.to_dict() == full.schedule.to_dict()
    assert model.num_timesteps == 6 * E
    # Restored from the checkpoint file (no in-memory copy in the resumed callback).
    mastered_params = algo.load(run / "mastered_obs-0.2.zip").policy.state_dict()
    assert same_params(model.policy.state_dict(), mastered_params)


def test_resume_with_a_different_curriculum_is_refused(tmp_path):
    env, eval_env = make_venv("obs"), make_venv("obs")
    callback = CurriculumCallback(
        eval_env,
        {"obs": {"step": 0.1}},
        eval_freq=E,
        evaluate_fn=lambda *a: 0.0,
        save_path=tmp_path,
    )
    make_model(PPO, env).learn(E, callback=callback)
    with pytest.raises(ValueError, match="different curriculum"):
        CurriculumCallback(eval_env, {"obs": {"step": 0.2}}, save_path=tmp_path, resume=True)


class SequenceEval:
    """evaluate_fn: returns scripted success rates in order and records the episode counts."""

    def __init__(self, rates):
        self.rates = list(rates)
        self.episodes: list[int] = []

    def __call__(self, model, eval_env, n_episodes, deterministic):
        self.episodes.append(n_episodes)
        return self.rates.pop(0) if self.rates else 0.0


def test_confirmation_evaluations_use_their_own_episode_count():
    env, eval_env = make_venv("obs"), make_venv("obs")
    evaluate = SequenceEval([0.95, 0.80, 0.95, 0.97, 0.0])
    callback = CurriculumCallback(
        eval_env,
        {"obs": {"step": 0.1}},
        eval_freq=E,
        n_eval_episodes=20,
        confirm_episodes=500,
        patience=1,
        stage0_patience=3,
        evaluate_fn=evaluate,
    )
    make_model(PPO, env).learn(BUDGET, callback=callback)
    # lucky 0.95 (20 episodes) rejected by 500 episodes; then 0.95 confirmed by 0.97
    assert evaluate.episodes == [20, 500, 20, 500, 20]
    events = [e["event"] for e in callback.history]
    assert events[:6] == [
        "confirming",
        "unconfirmed",
        "not_mastered",
        "confirming",
        "mastered",
        "raised",
    ]
    assert callback.mastered == {"obs": 0.0} and callback.done


@pytest.mark.parametrize("train_on", [False, True])
def test_train_on_spends_the_whole_budget_at_the_mastered_levels(train_on):
    env, eval_env = make_venv("obs"), make_venv("obs")
    budget = 40 * E
    callback = CurriculumCallback(
        eval_env,
        {"obs": {"step": 0.1}},
        eval_freq=E,
        patience=1,
        train_on=train_on,
        evaluate_fn=ScriptedEval(eval_env, obs=0.1),
    )
    model = make_model(PPO, env)
    model.learn(budget, callback=callback)
    assert callback.done and callback.mastered == {"obs": 0.1}
    train_holder = holder(env, "obs")
    if train_on:
        assert model.num_timesteps >= budget
        done_at = callback.history[-1]["timesteps"]
        assert done_at < budget / 4  # the curriculum ended early, training went on
        assert train_holder.std == 0.1  # ... at the mastered level
        assert set(train_holder.seen[done_at + 1 :]) == {0.1}
    else:
        assert model.num_timesteps < budget / 4


def test_training_on_ends_with_the_last_model_that_held_its_confirmation():
    """After saturation the callback keeps evaluating at the mastered levels: a pass whose
    confirmation fails keeps nothing, a confirmed pass keeps the model, later failures do not
    replace it, and the run ends with that kept model, not the last one trained."""
    env, eval_env = make_venv("obs"), make_venv("obs")
    before = ScriptedEval(eval_env, obs=0.1)
    after = [1.0, 0.0, 1.0, 1.0] + [0.0] * 1000  # eval, failed confirm, eval, confirm, fails
    seen: list[tuple[int, dict]] = []

    def evaluate(model, venv, n_episodes, deterministic):
        if not callback.done:
            return before(model, venv, n_episodes, deterministic)
        seen.append((n_episodes, copy.deepcopy(model.policy.state_dict())))
        return after[len(seen) - 1]

    callback = CurriculumCallback(
        eval_env,
        {"obs": {"step": 0.1}},
        eval_freq=E,
        patience=1,
        confirm_episodes=7,
        train_on=True,
        evaluate_fn=evaluate,
    )
    model = make_model(PPO, env)
    model.learn(30 * E, callback=callback)
    assert callback.done and callback.mastered == {"obs": 0.1}
    assert [n for n, _ in seen[:4]] == [100, 7, 100, 7]  # each pass is confirmed
    assert len(seen) > 6 and all(n == 100 for n, _ in seen[4:])  # failures: no confirmation
    assert callback.n_held == 1
    kept, last = seen[3][1], seen[-1][1]
    final = model.policy.state_dict()
    assert all(torch.equal(final[k], kept[k]) for k in kept)
    assert not all(torch.equal(last[k], kept[k]) for k in kept)  # training went on after it
    assert model.num_timesteps >= 30 * E


def test_restore_at_end_false_ends_with_the_model_as_trained(tmp_path):
    """``restore_at_end=False`` (a sweep's ``selection: final``): training on ends with the
    model as trained, not the kept one; the kept one stays on disk at ``last_model_path``."""
    from sb3_cl_callbacks.persist import load_weights

    env, eval_env = make_venv("obs"), make_venv("obs")
    before = ScriptedEval(eval_env, obs=0.1)
    kept: list[dict] = []

    def evaluate(model, venv, n_episodes, deterministic):
        if not callback.done:
            kept.append(copy.deepcopy(model.policy.state_dict()))
            return before(model, venv, n_episodes, deterministic)
        return 0.0  # never held again while training on

    callback = CurriculumCallback(
        eval_env,
        {"obs": {"step": 0.1}},
        eval_freq=E,
        patience=1,
        train_on=True,
        restore_at_end=False,
        save_path=tmp_path,
        evaluate_fn=evaluate,
    )
    model = make_model(PPO, env)
    model.learn(30 * E, callback=callback)
    assert callback.done and callback.mastered == {"obs": 0.1}
    on_disk = load_weights(callback.last_model_path)["policy"]
    final = model.policy.state_dict()
    assert not all(torch.equal(final[k], on_disk[k]) for k in on_disk)  # not restored
    mastered_at = [e["timesteps"] for e in callback.history if e["event"] == "mastered"][-1]
    assert model.num_timesteps >= 30 * E > 4 * mastered_at  # it trained on long after


def test_with_the_plugins_real_envs_and_default_evaluator():
    """No scripted evaluator: the plugin's VecEnvs (noise wrappers under VecNormalize, the
    evaluation env with the training env's chain shape) and the callback's own
    evaluate_success_rate, reading info["is_success"] of whole game episodes."""
    import sb3_robust_cl

    def make(seed, training):
        venv = sb3_robust_cl.make_vec_env(
            "simple_spread_v3", 2, seed=seed, N=1, max_cycles=8, success_rule="any"
        )
        return VecNormalize(venv, training=training, norm_reward=training)

    class SeesStatistics(VecEnvWrapper):
        """Records, at each evaluation's reset, whether the training statistics were synced."""

        synced: list[bool] = []

        def reset(self):
            self.synced.append(bool(np.array_equal(self.venv.obs_rms.mean, env.obs_rms.mean)))
            return self.venv.reset()

        def step_wait(self):
            return self.venv.step_wait()

    env = make(0, True)
    eval_env = SeesStatistics(make(1, False))
    callback = CurriculumCallback(
        eval_env,
        {"obs": {"step": 0.1, "limit": 0.3}},
        threshold=0.01,
        eval_freq=16,
        n_eval_episodes=10,
        patience=1,
        deterministic=False,
    )
    model = PPO(
        "MlpPolicy",
        env,
        n_steps=16,
        batch_size=32,
        n_epochs=1,
        seed=0,
        policy_kwargs=dict(net_arch=[8]),
    )
    model.learn(400, callback=callback)
    assert callback.n_evaluations > 0 and callback.history
    # the eval env ran at the curriculum's levels and with the training statistics
    (holder,) = find_level_holders(eval_env, "obs")
    assert holder.std == callback.levels["obs"]
    assert eval_env.synced and all(eval_env.synced)  # every evaluation saw the training's
    successes = [e["success"] for e in callback.history if e["success"] is not None]
    assert all(s in {k / 10 for k in range(11)} for s in successes)  # whole episodes of 10


# ---------------------------------------------------------------------- pluggable schedules


class UpWhilePassing:
    """A curriculum algorithm written against the protocol only (no probes, no confirmations,
    no timesteps): one kind goes up by ``step`` after each passing evaluation; the first
    failure goes back to the last passing level and ends the curriculum."""

    algorithm = "up_while_passing"

    def __init__(self, step: float, threshold: float = 0.5):
        self.step, self.threshold = step, threshold
        self.k, self.best, self.done = 0, None, False
        self.history: list[dict] = []

    @property
    def levels(self):
        return {"obs": round(self.k * self.step, 10)}

    @property
    def mastered(self):
        return {"obs": None if self.best is None else round(self.best * self.step, 10)}

    def report(self, success, timesteps):
        passed = success > self.threshold
        event = {"event": "up" if passed else "stop", "kind": "obs", "levels": self.levels}
        self.history.append({**event, "success": success, "timesteps": timesteps})
        if passed:
            self.best, self.k = self.k, self.k + 1
            return "mastered"
        self.k, self.done = self.best or 0, True
        return "saturated"

    def to_dict(self):
        state = {"k": self.k, "best": self.best, "done": self.done, "history": self.history}
        return {"config": {"step": self.step, "threshold": self.threshold}, "state": state}

    @classmethod
    def from_dict(cls, data):
        schedule = cls(**data["config"])
        for key, value in data["state"].items():
            setattr(schedule, key, value)
        return schedule


def test_a_schedule_written_against_the_protocol_plugs_into_the_callback(tmp_path):
    env, eval_env = make_venv("obs"), make_venv("obs")
    evaluate = ScriptedEval(eval_env, obs=0.2)
    model = make_model(PPO, env)
    capture = Capture()
    model.set_logger(Logger(folder=None, output_formats=[capture]))
    callback = CurriculumCallback(
        eval_env,
        schedule=UpWhilePassing(0.1),
        eval_freq=E,
        n_eval_episodes=3,
        probe_episodes=7,  # no probes: the schedule has none
        evaluate_fn=evaluate,
        save_path=tmp_path,
    )
    model.learn(BUDGET, callback=callback)

    assert holder(env, "obs").seen == [0.0] * E + [0.1] * E + [0.2] * E + [0.3] * E
    assert evaluate.calls == [(0.0, 3), (0.1, 3), (0.2, 3), (0.3, 3)]
    assert model.num_timesteps == 4 * E and callback.done
    assert callback.mastered == {"obs": 0.2} and callback.levels == {"obs": 0.2}
    assert [e["event"] for e in callback.history] == ["up", "up", "up", "stop"]
    # "saturated" restored the model that mastered 0.2
    mastered_params = PPO.load(tmp_path / "mastered_obs-0.2.zip").policy.state_dict()
    assert same_params(model.policy.state_dict(), mastered_params)
    state = json.loads((tmp_path / STATE_FILE).read_text())
    assert state["algorithm"] == "up_while_passing" and state["schedule_class"].endswith(
        "UpWhilePassing"
    )
    assert state["schedule"] == callback.schedule.to_dict() and state["skip_ahead_jumps"] == 0
    logged = [d for d in capture.dumps if "curriculum/success_rate" in d]
    assert [d["curriculum/level/obs"] for d in logged] == [0.1, 0.2, 0.3, 0.2]
    assert not [key for d in logged for key in d if key.endswith(("stage", "jumps"))]

    again = CurriculumCallback(
        eval_env, schedule=UpWhilePassing(0.1), save_path=tmp_path, resume=True
    )
    assert again.resumed and again.done and again.history == callback.history
    with pytest.raises(ValueError, match="different curriculum"):
        CurriculumCallback(eval_env, schedule=UpWhilePassing(0.2), save_path=tmp_path, resume=True)


def test_a_ready_lookahead_schedule_runs_as_the_one_built_from_kinds():
    histories = []
    for make in (
        lambda: {"kinds": {"obs": {"step": 0.1}}, "skip_ahead": True, "patience": 2},
        lambda: {"schedule": CurriculumSchedule({"obs": {"step": 0.1}}, patience=2)},
    ):
        env, eval_env = make_venv("obs"), make_venv("obs")
        callback = CurriculumCallback(
            eval_env, eval_freq=E, evaluate_fn=ScriptedEval(eval_env, obs=0.3), **make()
        )
        make_model(PPO, env).learn(BUDGET, callback=callback)
        histories.append(callback.history)
        assert callback.mastered == {"obs": 0.3} and callback.skip_ahead_jumps == 3
    assert histories[0] == histories[1]


def test_resuming_with_another_algorithm_is_refused_naming_both(tmp_path):
    env, eval_env = make_venv("obs"), make_venv("obs")
    callback = CurriculumCallback(
        eval_env,
        {"obs": {"step": 0.1}},
        eval_freq=E,
        evaluate_fn=lambda *a: 0.0,
        save_path=tmp_path,
    )
    make_model(PPO, env).learn(E, callback=callback)
    ramp = LinearRampSchedule({"obs": {"target": 0.5}}, ramp_steps=100)
    with pytest.raises(
        ValueError, match=r"'lookahead' curriculum \(.*CurriculumSchedule\).*'ramp' \(.*LinearRamp"
    ):
        CurriculumCallback(eval_env, schedule=ramp, save_path=tmp_path, resume=True)

    # a state file of the versions before pluggable schedules names no algorithm: a lookahead
    state = json.loads((tmp_path / STATE_FILE).read_text())
    del state["algorithm"], state["schedule_class"]
    (tmp_path / STATE_FILE).write_text(json.dumps(state))
    again = CurriculumCallback(eval_env, {"obs": {"step": 0.1}}, save_path=tmp_path, resume=True)
    assert again.resumed and again.n_evaluations == 1
    with pytest.raises(ValueError, match=r"'lookahead' curriculum.*'ramp'"):
        CurriculumCallback(eval_env, schedule=ramp, save_path=tmp_path, resume=True)


def test_bad_schedule_arguments_raise():
    eval_env = make_venv("obs")
    ramp = LinearRampSchedule({"obs": {"target": 0.5}}, ramp_steps=100)
    with pytest.raises(ValueError, match="`kinds`.*or `schedule`.*got neither"):
        CurriculumCallback(eval_env)
    with pytest.raises(ValueError, match="not both"):
        CurriculumCallback(eval_env, {"obs": {"step": 0.1}}, schedule=ramp)
    with pytest.raises(ValueError, match=r"object lacks levels, mastered, done, report"):
        CurriculumCallback(eval_env, schedule=object())
    with pytest.raises(ValueError, match=r"`threshold=0\.8` is a setting of the schedule"):
        CurriculumCallback(eval_env, schedule=ramp, threshold=0.8)
    with pytest.raises(ValueError, match=r"`skip_ahead=True` is a setting of the schedule"):
        CurriculumCallback(eval_env, schedule=ramp, skip_ahead=True)
    with pytest.raises(ValueError, match="LinearRampSchedule never asks for a confirmation"):
        CurriculumCallback(eval_env, schedule=ramp, confirm_episodes=500)
    confirming = CurriculumSchedule({"obs": {"step": 0.1}}, confirm=True)
    with pytest.raises(ValueError, match="asks for confirmation.*give `confirm_episodes`"):
        CurriculumCallback(eval_env, schedule=confirming)
    with pytest.raises(ValueError, match=r"`setters` names kind 'knob'.*\(obs\)"):
        CurriculumCallback(eval_env, schedule=ramp, setters={"knob": set_knob})
    with pytest.raises(ValueError, match="`update_freq` must be an integer >= 1, got 0"):
        CurriculumCallback(eval_env, schedule=ramp, update_freq=0)


# ---------------------------------------------------------------------- the linear ramp

STAIRS = {"obs": {"target": 0.4, "step": 0.1}}  # 0.1 more every E agent-steps over 4 E


@pytest.mark.parametrize("algo", [PPO, DQN], ids=["PPO", "DQN"])
def test_a_ramp_moves_the_training_env_between_evaluations_and_never_on_them(algo, tmp_path):
    env, eval_env = make_venv("obs"), make_venv("obs")
    evaluate = ScriptedEval(eval_env, obs=0.2)
    callback = CurriculumCallback(
        eval_env,
        schedule=LinearRampSchedule(STAIRS, ramp_steps=4 * E),
        eval_freq=E,
        n_eval_episodes=3,
        evaluate_fn=evaluate,
        save_path=tmp_path,
    )
    model = make_model(algo, env)
    model.learn(BUDGET, callback=callback)

    # the level the step after t agent-steps sees is the ramp's at t, failures or not
    assert holder(env, "obs").seen == [0.0] * E + [0.1] * E + [0.2] * E + [0.3] * E
    assert evaluate.calls == [(0.1, 3), (0.2, 3), (0.3, 3), (0.4, 3)]
    assert [e["event"] for e in callback.history] == [
        "mastered",
        "mastered",
        "not_mastered",
        "not_mastered",
        "done",  # the evaluation at the target, at 4 E, ends the ramp and learn()
    ]
    assert model.num_timesteps == 4 * E and callback.done
    assert callback.mastered == {"obs": 0.2} and callback.levels == {"obs": 0.4}
    # the model kept at the last evaluation that beat the threshold is back
    mastered_params = algo.load(tmp_path / "mastered_obs-0.2.zip").policy.state_dict()
    assert same_params(model.policy.state_dict(), mastered_params)
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "curriculum_state.json",
        "latest_model.zip",
        "mastered_obs-0.1.zip",
        "mastered_obs-0.2.zip",
    ]
    state = json.loads((tmp_path / STATE_FILE).read_text())
    assert state["algorithm"] == "ramp" and state["schedule"] == callback.schedule.to_dict()


@pytest.mark.parametrize(("update_freq", "warmup"), [(1, 0), (4, 0), (1, E), (3, E)])
def test_a_continuous_ramp_reaches_the_training_env_every_update_freq_calls(update_freq, warmup):
    env, eval_env = make_venv("obs"), make_venv("obs")
    ramp = LinearRampSchedule({"obs": {"target": 0.5}}, ramp_steps=4 * E, warmup_steps=warmup)
    callback = CurriculumCallback(
        eval_env,
        schedule=ramp,
        eval_freq=E,
        update_freq=update_freq,
        evaluate_fn=ScriptedEval(eval_env, obs=1.0),
    )
    make_model(PPO, env).learn(BUDGET, callback=callback)
    end = 4 * E + warmup
    # the schedule is told the time every update_freq calls, and at every evaluation
    told = [max(t - t % update_freq, t - t % E) for t in range(end + 1)]
    line = [max(t - warmup, 0) / (8 * E) for t in told]  # 0.5 over 4 E, after the warm-up
    assert holder(env, "obs").seen == line[:end]
    assert callback.done and callback.mastered == {"obs": 0.5}
    assert [e["timesteps"] for e in callback.history if e["event"] == "mastered"] == list(
        range(E, end + 1, E)
    )


def test_training_on_after_a_ramp_stays_at_the_target_and_holds_the_mastered_levels():
    env, eval_env = make_venv("obs"), make_venv("obs")
    evaluate = ScriptedEval(eval_env, obs=0.2)
    callback = CurriculumCallback(
        eval_env,
        schedule=LinearRampSchedule(STAIRS, ramp_steps=4 * E),
        eval_freq=E,
        n_eval_episodes=3,
        train_on=True,
        evaluate_fn=evaluate,
    )
    model = make_model(PPO, env)
    model.learn(8 * E, callback=callback)
    assert model.num_timesteps == 8 * E and callback.done
    assert holder(env, "obs").seen[4 * E :] == [0.4] * 4 * E  # trained on at the target
    # evaluated on at the mastered level 0.2, which the model holds each time
    assert evaluate.calls[4:] == [(0.2, 3)] * 4 and callback.n_held == 4
    assert same_params(model.policy.state_dict(), evaluate.params[-1])  # the last one held


def test_a_ramp_resumed_mid_way_continues_the_same_levels(tmp_path):
    def curriculum(eval_env, **kwargs):
        return CurriculumCallback(
            eval_env,
            schedule=LinearRampSchedule(STAIRS, ramp_steps=4 * E),
            eval_freq=E,
            evaluate_fn=ScriptedEval(eval_env, obs=0.2),
            save_path=tmp_path,
            **kwargs,
        )

    env, eval_env = make_venv("obs"), make_venv("obs")
    first = curriculum(eval_env)
    make_model(PPO, env).learn(2 * E, callback=first)
    assert not first.done and first.levels == {"obs": 0.2}

    env, eval_env = make_venv("obs"), make_venv("obs")
    model = PPO.load(CurriculumCallback.load_state(tmp_path)["latest_model_path"], env=env)
    second = curriculum(eval_env, resume=True)
    assert second.resumed and second.mastered == {"obs": 0.2}
    model.learn(BUDGET, callback=second, reset_num_timesteps=False)
    assert holder(env, "obs").seen == [0.2] * E + [0.3] * E  # the line goes on from 2 E
    assert [e["event"] for e in second.history] == [
        "mastered",
        "mastered",
        "not_mastered",
        "not_mastered",
        "done",
    ]
    assert model.num_timesteps == 4 * E and second.mastered == {"obs": 0.2}


def test_from_config_builds_a_ramp_callback_from_a_yaml_block():
    KNOB_CALLS.clear()
    env, eval_env = make_venv("obs"), make_venv("obs")
    block = {
        "algorithm": "ramp",
        "kinds": {"obs": {"target": 0.4, "step": 0.1}, "knob": {"target": 2.0, "setter": set_knob}},
        "ramp_steps": 4 * E,
        "eval_freq": E,
        "update_freq": E,
        "threshold": 0.5,
    }
    callback = CurriculumCallback.from_config(
        eval_env, block, evaluate_fn=ScriptedEval(eval_env, obs=0.2)
    )
    assert isinstance(callback.schedule, LinearRampSchedule) and callback.eval_freq == E
    assert callback.schedule.threshold == 0.5 and callback.update_freq == E
    make_model(PPO, env).learn(BUDGET, callback=callback)
    assert holder(env, "obs").seen == [0.0] * E + [0.1] * E + [0.2] * E + [0.3] * E
    # training start; then every E the update, and again after the evaluation
    assert KNOB_CALLS == [0.0, 0.5, 0.5, 1.0, 1.0, 1.5, 1.5, 2.0, 2.0]
    assert callback.mastered == {"obs": 0.2, "knob": 1.0}

    lookahead = CurriculumCallback.from_config(
        eval_env, {"kinds": {"obs": {"step": 0.1}}, "patience": 3}
    )
    assert isinstance(lookahead.schedule, CurriculumSchedule)
    assert lookahead.schedule.patience == 3


@pytest.mark.parametrize(
    ("block", "match"),
    [
        ({"algorithm": "rmap"}, r"'rmap': did you mean 'ramp'\?"),
        (
            {
                "algorithm": "ramp",
                "kinds": {"obs": {"target": 0.5}},
                "ramp_steps": 9,
                "patience": 2,
            },
            r"unknown key 'patience' in a ramp curriculum config",
        ),
        (
            {"algorithm": "ramp", "kinds": {"obs": {"target": 0.5}}, "ramp_step": 9},
            r"'ramp_step'.*did you mean 'ramp_steps'",
        ),
        (
            {"kinds": {"obs": {"step": 0.1}}, "ramp_steps": 9},
            r"unknown key 'ramp_steps' in a lookahead",
        ),
        ({"kinds": {"obs": {"step": 0.1}}, "eval_frq": 9}, r"did you mean 'eval_freq'"),
        ({"algorithm": "ramp", "kinds": {"obs": {"target": 0.5}}}, r"`ramp_steps` is required"),
    ],
)
def test_bad_config_blocks_raise_value_error(block, match):
    with pytest.raises(ValueError, match=match):
        CurriculumCallback.from_config(make_venv("obs"), block)


def test_the_wilson_confirmation_counts_the_confirmations_own_episodes():
    """0.93 over 500 confirmation episodes has a Wilson lower bound above 0.9 (0.905); over the
    evaluation's 20 it would not (0.77): the bound must be taken with the confirmation's count."""
    from sb3_cl_callbacks.schedule import wilson_lower_bound

    assert wilson_lower_bound(0.93, 500) > 0.9 > wilson_lower_bound(0.93, 20)
    env, eval_env = make_venv("obs"), make_venv("obs")
    evaluate = SequenceEval([0.95, 0.93, 0.0, 0.0])
    callback = CurriculumCallback(
        eval_env,
        {"obs": {"step": 0.1}},
        eval_freq=E,
        n_eval_episodes=20,
        confirm_episodes=500,
        confirm_z=1.96,
        patience=1,
        evaluate_fn=evaluate,
    )
    make_model(PPO, env).learn(BUDGET, callback=callback)
    assert evaluate.episodes[:2] == [20, 500]
    events = [e["event"] for e in callback.history]
    assert events[:3] == ["confirming", "mastered", "raised"], events


def test_the_callback_keeps_its_earlier_name_as_an_alias():
    import sb3_cl_callbacks
    from sb3_cl_callbacks.curriculum import CurriculumCallback, LookaheadCurriculumCallback

    assert LookaheadCurriculumCallback is CurriculumCallback
    assert sb3_cl_callbacks.LookaheadCurriculumCallback is sb3_cl_callbacks.CurriculumCallback


KNOB = []


def test_training_on_after_a_ramp_with_a_setter_goes_back_to_the_target():
    """A setter's knob is shared by the training and evaluation envs: after each evaluation
    at the mastered level the training goes on at the ramp's target, not at that level."""
    KNOB.clear()
    env, eval_env = make_venv("obs"), make_venv("obs")
    callback = CurriculumCallback(
        eval_env,
        schedule=LinearRampSchedule(STAIRS, ramp_steps=4 * E),
        setters={"obs": KNOB.append},
        eval_freq=E,
        n_eval_episodes=3,
        train_on=True,
        evaluate_fn=lambda *args: 1.0 if KNOB[-1] <= 0.2 else 0.0,
    )
    model = make_model(PPO, env)
    model.learn(8 * E, callback=callback)
    assert callback.done and callback.n_held >= 1
    assert KNOB[-1] == 0.4  # the knob ends at the target, where training goes on
    after = KNOB[KNOB.index(0.4) :]  # from the ramp's end on: evaluations at 0.2, training at 0.4
    assert after.count(0.2) == callback.n_held >= 1
    assert all(after[i + 1] == 0.4 for i, level in enumerate(after) if level == 0.2)


class CountsEvaluations:
    def __init__(self):
        self.calls = 0

    def __call__(self, model, eval_env, n_episodes, deterministic):
        self.calls += 1
        return 0.0


def test_a_callback_called_now_and_then_evaluates_once_per_block_it_crossed():
    """Under EveryNTimesteps(14) on 2 sub-envs the callback is called every 14 agent-steps:
    with eval_freq 5 calls (10 agent-steps) each call crosses a block and evaluates; with 20
    (40 agent-steps) once per 40 agent-steps, as when it is called at every step."""
    from stable_baselines3.common.callbacks import EveryNTimesteps

    counts = {}
    for eval_freq, nested in ((5, True), (20, True), (20, False)):
        env, eval_env = make_venv("obs", n_envs=2), make_venv("obs")
        evaluate = CountsEvaluations()
        callback = CurriculumCallback(
            eval_env,
            {"obs": {"step": 0.1}},
            eval_freq=eval_freq,
            patience=10**6,
            evaluate_fn=evaluate,
        )
        outer = EveryNTimesteps(14, callback) if nested else callback
        make_model(PPO, env).learn(320, callback=outer)
        counts[eval_freq, nested] = (evaluate.calls, callback.n_calls)
    assert counts[5, True][0] == counts[5, True][1] == 22  # every call: 14 > 10 agent-steps
    # once per 40 agent-steps crossed: by the last call (22 x 14 = 308) 7, by 320 steps 8
    assert (counts[20, True][0], counts[20, False][0]) == (308 // 40, 320 // 40)


def test_settings_that_would_be_silently_wrong_are_refused():
    env, eval_env = make_venv("obs"), make_venv("obs")
    with pytest.raises(ValueError, match=r"`confirm_z=1.96` tests confirmation evaluations"):
        CurriculumCallback(eval_env, {"obs": {"step": 0.1}}, confirm_z=1.96)
    callback = CurriculumCallback(eval_env, {"obs": {"step": 0.1}})
    with pytest.raises(ValueError, match="training env is a VecNormalize but the evaluation"):
        make_model(PPO, VecNormalize(env)).learn(BUDGET, callback=callback)
    plain = DummyVecEnv([lambda: CountingEnv(1)])  # no level holder: evaluations unperturbed
    callback = CurriculumCallback(plain, {"obs": {"step": 0.1}}, eval_freq=10 * E)
    with pytest.warns(UserWarning, match=r"no level holder for kind\(s\) \['obs'\]"):
        make_model(PPO, make_venv("obs")).learn(E, callback=callback)


def test_skip_ahead_that_never_fails_stops_with_an_error_not_a_hang():
    env, eval_env = make_venv("obs"), make_venv("obs")
    callback = CurriculumCallback(
        eval_env, {"obs": {"step": 0.1}}, eval_freq=E, skip_ahead=True, evaluate_fn=lambda *a: 1.0
    )
    with pytest.raises(RuntimeError, match="SkipAhead passed 1000 probes in a row"):
        make_model(PPO, env).learn(BUDGET, callback=callback)


def test_a_moved_run_folder_still_restores_its_mastered_model(tmp_path):
    """The state names checkpoints by absolute path; after the folder moved, saturation finds
    them by name in save_path, and one gone from both places is an error, not a silent keep."""
    env, eval_env = make_venv("obs"), make_venv("obs")
    evaluate = ScriptedEval(eval_env, obs=0.1)
    first = tmp_path / "first"
    kinds = {"obs": {"step": 0.1, "limit": 0.3}}
    settings = dict(eval_freq=E, patience=2, skip_ahead=False)
    callback = CurriculumCallback(
        eval_env, kinds, save_path=first, evaluate_fn=evaluate, **settings
    )
    model = make_model(PPO, env)
    model.learn(3 * E, callback=callback)  # masters 0 and 0.1, then one failure at 0.2
    assert callback.mastered == {"obs": 0.1} and not callback.done
    moved = tmp_path / "moved"
    first.rename(moved)
    mastered = [p for p in moved.glob("mastered_*.zip") if "0.1" in p.name]
    assert len(mastered) == 1
    resumed = CurriculumCallback(
        eval_env, kinds, save_path=moved, resume=True, evaluate_fn=evaluate, **settings
    )
    model.learn(2 * E, callback=resumed, reset_num_timesteps=False)
    assert resumed.done  # saturated at 0.2: the mastered model restored from moved/
    from sb3_cl_callbacks import load_weights

    saved = load_weights(mastered[0])["policy"]
    assert same_params(model.policy.state_dict(), saved)
    mastered[0].unlink()
    again = CurriculumCallback(
        eval_env, kinds, save_path=moved, resume=True, evaluate_fn=evaluate, **settings
    )
    again.init_callback(model)  # the state alone is what counts: no training
    with pytest.raises(FileNotFoundError, match="recorded in the curriculum state is gone"):
        again.restore_mastered()
