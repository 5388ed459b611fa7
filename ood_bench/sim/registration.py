"""Environment ids: registered with gymnasium by string entry point (cheap) and with ManiSkill by class."""

from __future__ import annotations

from ..benchmark import protocol

ENTRY_POINT = "ood_bench.sim.env:PickEnv"
# What the env loads from the asset cache besides its episodes' objects (groups of assets/manifest.json), declared
# with its ids as ManiSkill's register_env declares asset_download_ids: a run checks them before it builds an env
ENV_ASSET_GROUPS = ("robot", "overlay")

# id -> default kwargs of ood_bench.sim.env.PickEnv
ENV_IDS = {
    "OodBench-PickCokeCanHorizontal-v0": dict(target="coke_can", orientation="horizontal"),
    "OodBench-PickCokeCanVertical-v0": dict(target="coke_can", orientation="vertical"),
    "OodBench-PickCokeCanStanding-v0": dict(target="coke_can", orientation="standing"),
    "OodBench-PickObject-v0": dict(),  # any catalogue target, optional distractors (kwargs or reset options)
}


def register_gymnasium() -> None:
    try:
        import gymnasium
        from gymnasium.envs.registration import WrapperSpec
    except ImportError:  # a policy-only environment: nothing to register
        return
    horizon = protocol.horizon()
    for env_id, kwargs in ENV_IDS.items():
        if env_id in gymnasium.registry:
            continue
        gymnasium.register(
            env_id, entry_point=ENTRY_POINT, kwargs=dict(kwargs), max_episode_steps=horizon,
            disable_env_checker=True,  # observations are torch tensors, as in every ManiSkill env
            # ManiSkill's batched truncation in a wrapper that records its arguments, so gym.make(env.spec) works
            additional_wrappers=(WrapperSpec("TimeLimit", "ood_bench.sim.wrappers:TimeLimit",
                                             dict(max_episode_steps=horizon)),),
        )


def register_maniskill(env_cls) -> None:
    from mani_skill.utils.registration import REGISTERED_ENVS, register

    for env_id, kwargs in ENV_IDS.items():
        if env_id not in REGISTERED_ENVS:
            register(env_id, env_cls, max_episode_steps=protocol.horizon(), default_kwargs=dict(kwargs))
