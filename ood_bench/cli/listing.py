"""``ood-bench list``: the suites, policies, env ids and SimplerEnv task names, or a selection's episodes."""

from __future__ import annotations

from ..benchmark import protocol, suites
from .common import add_selection_arguments, select_episodes


def add_parser(sub) -> None:
    p = sub.add_parser("list", help="list suites, policies, env ids, SimplerEnv task names or a suite's episodes")
    p.add_argument("what", nargs="?", default="all", choices=["all", "suites", "policies", "envs", "tasks", "episodes"])
    add_selection_arguments(p, "ood")
    p.set_defaults(func=main)


def main(args) -> int:
    what = args.what
    if what in ("suites", "all"):
        _suites()
    if what in ("policies", "all"):
        _policies()
    if what in ("envs", "all"):
        from ..sim.registration import ENV_IDS

        print("env ids (gym.make('ood_bench:<id>')):")
        for name in ENV_IDS:
            print(f"  {name}")
    if what in ("tasks", "all"):
        _tasks()
    if what == "episodes":
        items, _ = select_episodes(args)
        for e in items:
            print(f"{e.id}\t{e.prompt}\txy=({e.spec.target.xy[0]:+.4f}, {e.spec.target.xy[1]:+.4f})\t{e.robot_texture}"
                  + (f"\tdistractors: {', '.join(d.object_id for d in e.spec.distractors)}" if e.spec.distractors else ""))
    return 0


def _suites() -> None:
    print("suites:")
    groups = suites.groups()
    targets = {s.name: ", ".join(s.targets) for s in suites.definitions()}
    for name in suites.suite_names():
        contents = targets.get(name) or " + ".join(groups[name])
        print(f"  {name:12s} {len(suites.episodes(name)):4d} episodes  {contents}")


def _policies() -> None:
    from ..policies import list_policies, load_policy_config

    print(f"policies (protocol: physics / control frequency, steps per episode; the benchmark's is "
          f"{protocol.default().label()}):")
    for name in list_policies():
        config = load_policy_config(name)
        print(f"  {name:18s} {str(config['display_name']):20s} {protocol.resolve(config['protocol']).label()}")


def _tasks() -> None:
    from ..simpler import tasks

    print("SimplerEnv task names (ood_bench.simpler.make(NAME); reset option obj_init_options episode_id N):")
    for name, task in tasks().items():
        print(f"  {name:45s} {len(task.episodes()):4d} episodes  {' + '.join(task.suite_names)}")
