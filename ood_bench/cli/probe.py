"""``ood-bench probe``: the depth probe of ReVLA's Fig. 3 on the benchmark's own scenes (docs: ReVLA).

```text
ood-bench probe render --data DIR [--episodes-per-suite K] [--steps 0 3 6 9]     (the simulator's .venv)
ood-bench probe depth --data DIR --out DIR (--policy NAME | --encoder ID_OR_PATH) [--backbone dino|siglip]
                      [--head linear|dpt]                                         (the encoder's environment)
```
"""

from __future__ import annotations

from .common import non_negative_int, number, positive_int


def add_parser(sub) -> None:
    probe = sub.add_parser("probe", help="the depth probe of ReVLA's Fig. 3 on the benchmark's own scenes")
    probe_sub = probe.add_subparsers(dest="probe_command", required=True, parser_class=type(probe))
    p = probe_sub.add_parser("render", help="render RGB-D pairs of a seeded set of episodes of every suite (simulator)")
    p.add_argument("--data", required=True, help="dataset folder (created; rerun the same command to resume)")
    p.add_argument("--suites", nargs="+", help="suites to draw episodes from (default: every suite)")
    p.add_argument("--episodes-per-suite", type=positive_int, default=8, help="episodes drawn per suite (default 8)")
    p.add_argument("--steps", nargs="+", type=non_negative_int, default=[0, 3, 6, 9],
                   help="control steps of the scripted oracle's approach to render (default 0 3 6 9; 0: the start)")
    p.add_argument("--test-fraction", type=number, default=0.375,
                   help="share of each suite's episodes held out for evaluation (default 0.375: 3 of 8)")
    p.add_argument("--seed", type=int, default=0, help="which episodes are drawn and held out (default 0)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=render)

    p = probe_sub.add_parser("depth", help="fit a depth probe on an encoder's patch features and report it")
    p.add_argument("--data", required=True, help="a dataset of `ood-bench probe render`")
    p.add_argument("--out", required=True, help="results folder: probe.json, probe.csv, figure.png, index.html "
                                                "(each encoder probed adds its rows)")
    which = p.add_mutually_exclusive_group(required=True)
    which.add_argument("--policy", help="a policy config (openvla, revla-ds-gradual, ...): its checkpoint's encoder")
    which.add_argument("--encoder", help="a timm id, a timm model folder or weight file, or a control: "
                                         "control:depth (features from the depth map), control:noise, control:position")
    p.add_argument("--checkpoint", help="with --policy: a checkpoint folder or hub id in place of the config's")
    p.add_argument("--backbone", default="dino", choices=["dino", "siglip"],
                   help="with --policy: which of its encoders (default dino)")
    p.add_argument("--layer", default="penultimate",
                   help="block whose patch tokens are read: penultimate (what OpenVLA's LLM sees; default), last, "
                        "or a block index")
    p.add_argument("--head", default="linear", choices=["linear", "dpt"],
                   help="linear: closed-form ridge per patch (default); dpt: a small DPT-style head")
    p.add_argument("--dpt-steps", type=positive_int, default=600, help="DPT head: training steps (default 600)")
    p.add_argument("--seed", type=int, default=0, help="DPT head and control encoders: the seed (default 0)")
    p.add_argument("--label", help="the encoder's name in the results (default: derived from --policy/--encoder)")
    p.add_argument("--device", default="auto", help="auto (cuda when there is one), cpu, cuda, cuda:N")
    p.add_argument("--batch-size", type=positive_int, default=8)
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=depth)


def render(args) -> int:
    from ..revla.probe.render import RenderSettings, render_dataset

    settings = RenderSettings.create(suites=args.suites, episodes_per_suite=args.episodes_per_suite,
                                     steps=args.steps, test_fraction=args.test_fraction, seed=args.seed)
    summary = render_dataset(args.data, settings, progress=not args.quiet)
    print(f"{summary['folder']}: {summary['samples']} RGB-D pairs of {summary['episodes']} episodes "
          f"({summary['rendered']} rendered now, {summary['cached']} cached) in {summary['seconds']:.0f} s")
    return 0


def depth(args) -> int:
    from ..revla.probe.run import ProbeRequest, run_probe

    request = ProbeRequest(data=args.data, out=args.out, policy=args.policy, encoder=args.encoder,
                           checkpoint=args.checkpoint, backbone=args.backbone, layer=args.layer, head=args.head,
                           dpt_steps=args.dpt_steps, seed=args.seed, label=args.label, device=args.device,
                           batch_size=args.batch_size, progress=not args.quiet)
    result = run_probe(request)
    rows = result["summary"]
    print(f"{result['label']} ({result['head']}): held-out delta<1.25 {rows['delta1']:.3f}, AbsRel "
          f"{rows['absrel']:.3f}, RMSE {rows['rmse']:.3f} m over {rows['n']} cells; {result['out']}/index.html")
    return 0
