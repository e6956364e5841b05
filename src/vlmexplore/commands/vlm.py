"""``vlmexplore vlm check``: is the VLM server there, does it serve the model, can the model read an image?

The check an episode makes before it starts (``vlm.check = models``), then the vision check
(:func:`vlmexplore.vlm.vision.vision_check`), each said in one line. Exit 0 when the model read the
test image, 1 when it did not (a text-only model), 2 when the server, key or model is wrong.
"""

from __future__ import annotations

import argparse
import sys

from vlmexplore.commands.args import add_config_args, add_vlm_args, config_overrides
from vlmexplore.core.errors import UserError


def cmd_check(args: argparse.Namespace) -> int:
    from vlmexplore.core.config import make_config
    from vlmexplore.vlm.preflight import check
    from vlmexplore.vlm.providers import make_provider
    from vlmexplore.vlm.vision import vision_check

    cfg = make_config(args.preset, args.config_file, config_overrides(args)).vlm
    cfg.check = "models"
    if cfg.provider == "replay":
        raise UserError("vlm check asks a live provider; a replay has nothing to check (choose --vlm-provider)")
    provider = make_provider(cfg)
    try:
        listed = check(cfg, provider)
        model = provider.model or cfg.model
    finally:
        provider.close()
    where = cfg.base_url or f"the {cfg.provider} API"
    print(f"VLM check: {where} answers and serves model {model}" + (f" ({len(listed)} listed)" if listed else ""))
    if cfg.model != model:
        cfg.model = model
    seen = vision_check(cfg)
    print(seen.line, file=sys.stdout if seen.ok else sys.stderr)
    return 0 if seen.ok else 1


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser("vlm", help="check a VLM provider before a run",
                       description="Tools for the VLM that --selector vlm asks.")
    actions = p.add_subparsers(dest="vlm_command", metavar="ACTION")
    c = actions.add_parser(
        "check", help="check the server, the key and the model, and that the model reads images",
        description="One cheap request to the server (the check every VLM run makes), then one small image with "
        "a number to read: a text-only model is reported in one line before it is scored as a poor VLM. "
        "Exit 0: the model read the image; 1: it did not; 2: the server, key or model is wrong.")
    add_config_args(c, seed_help=None, max_distance=False, random_start_help=None)
    add_vlm_args(c, used_with="vlm check")
    c.set_defaults(func=cmd_check)
    p.set_defaults(func=lambda args: (p.print_help(), 2)[1])
