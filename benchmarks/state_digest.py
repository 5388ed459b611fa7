"""A digest of every simulated state along the scripted oracle's episodes: the check that a speed-up changed no bit.

    .venv/bin/python benchmarks/state_digest.py EPISODE_ID ... [--steps N] > digests.json

A record holds a handful of outcome fields; two simulators can agree on them and still differ in the last bits of
a pose. This runs each episode with the scripted oracle (physics only, as ``ood-bench run`` does) and hashes, after
the reset and after every control step, the robot's joint positions and velocities by joint name, every robot
link that has collision shapes (the bodies that touch anything; the others are frames fixed to one of them) by
link name, every object's pose and velocity, and the action: equal digests before and after a change mean the same
states bit for bit.
Prints one JSON object: per episode the digest, the step count and the outcome.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os

import numpy as np

os.environ.setdefault("OMP_NUM_THREADS", "1")


def state_bytes(env) -> bytes:
    """The simulated state as bytes, independent of the order SAPIEN keeps joints and links in."""
    robot = env.agent._px_robot
    parts = []
    joints = [j for j in robot.get_active_joints()]
    qpos, qvel = np.asarray(robot.get_qpos()), np.asarray(robot.get_qvel())
    for i, joint in sorted(enumerate(joints), key=lambda x: x[1].name):
        parts.append(joint.name.encode() + qpos[i].tobytes() + qvel[i].tobytes())
    for link in sorted(robot.get_links(), key=lambda link: link.name):
        if link.collision_shapes:
            pose = link.entity_pose
            parts.append(link.name.encode() + np.asarray(pose.p).tobytes() + np.asarray(pose.q).tobytes())
    for actor in [env.target] + env.distractor_actors:
        body = actor._objs[0]
        pose = body.pose
        parts.append(actor.name.encode() + np.asarray(pose.p).tobytes() + np.asarray(pose.q).tobytes())
        parts.append(np.asarray(actor.linear_velocity).tobytes() + np.asarray(actor.angular_velocity).tobytes())
    return b"".join(parts)


def digest_episode(env, policy, episode, max_steps: int) -> dict:
    digest = hashlib.sha256()
    env.reset(options={"episode": episode.spec})
    policy.reset(episode.prompt)
    digest.update(state_bytes(env))
    steps, info = 0, {}
    for step in range(max_steps):
        observation = dict(instruction=episode.prompt, step=step, episode_index=episode.grid_index,
                           state=env.privileged_state())
        action = np.asarray(policy.act(observation), dtype=np.float64)
        _, _, _, _, info = env.step(action)
        digest.update(action.tobytes() + state_bytes(env))
        steps = step + 1
        if policy.should_terminate():
            break
    return dict(digest=digest.hexdigest(), steps=steps, success=bool(info["success"]))


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("episodes", nargs="+")
    parser.add_argument("--steps", type=int, default=None, help="at most N control steps (default: the horizon)")
    args = parser.parse_args()
    from ood_bench.benchmark import protocol, suites
    from ood_bench.policies import make_policy
    from ood_bench.run.rollout import STATE_OBS_MODE, make_env

    benchmark = protocol.default()
    env = make_env(benchmark, STATE_OBS_MODE)
    policy = make_policy("scripted")
    steps = args.steps or benchmark.max_episode_steps
    out = {e: digest_episode(env, policy, suites.find_episode(e), steps) for e in args.episodes}
    env.close()
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
