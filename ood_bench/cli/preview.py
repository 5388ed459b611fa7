"""``ood-bench preview``: an episode's first frame, or a contact sheet of a selection."""

from __future__ import annotations

import sys
from pathlib import Path

from ..benchmark import suites
from .common import add_selection_arguments, positive_float, positive_int, select_episodes


def add_parser(sub) -> None:
    p = sub.add_parser("preview", help="render the first frame of an episode, or a contact sheet of a selection")
    p.add_argument("episode", nargs="?", help="episode id, e.g. single/pear/004")
    add_selection_arguments(p, "ood")
    p.add_argument("--out", help="image path (.png or .jpg)")
    p.add_argument("--columns", type=positive_int, default=9, help="contact sheet columns")
    p.add_argument("--scale", type=positive_float, default=0.25, help="contact sheet tile scale")
    p.set_defaults(func=main)


def main(args) -> int:
    from ..run import media, preview

    items = [suites.find_episode(args.episode)] if args.episode else select_episodes(args)[0]
    frames = preview.first_frames(items, log=(lambda m: print(m, file=sys.stderr)) if len(items) > 1 else None)
    if len(items) == 1:
        out = media.save_image(Path(args.out or f"{items[0].id.replace('/', '__')}.png"), frames[0])
    else:
        sheet = media.contact_sheet(frames, [media.short_label(e.id) for e in items], columns=args.columns,
                                    scale=args.scale)
        out = media.save_image(Path(args.out or f"{args.suite}_contact_sheet.png"), sheet)
    print(out)
    return 0
