"""Environment ids: registered with gymnasium by string entry point (cheap) and with ManiSkill by class."""

from __future__ import annotations

from . import protocol

ENTRY_POINT = "ood_bench.env:PickEnv"

# id -> default kwargs of ood_bench.env.PickEnv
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
            additional_wrappers=(WrapperSpec("MSTimeLimit", "mani_skill.utils.registration:TimeLimitWrapper",
                                             dict(max_episode_steps=horizon)),),
        )


def register_maniskill(env_cls) -> None:
    from mani_skill.utils.registration import REGISTERED_ENVS, register

    for env_id, kwargs in ENV_IDS.items():
        if env_id not in REGISTERED_ENVS:
            register(env_id, env_cls, max_episode_steps=protocol.horizon(), default_kwargs=dict(kwargs))
