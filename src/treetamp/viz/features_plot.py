"""What the learned policy sees: the target's two height maps and its five predicted probabilities."""
from __future__ import annotations

from pathlib import Path

from treetamp import cli_args
from treetamp.errors import InputError


def target_view(scene, target: str | None = None) -> dict:
    """Render the object-centred view of `target` (default: the goal's box) and score it."""
    from treetamp.heuristics.features import COARSE_WINDOW, FINE_WINDOW
    from treetamp.heuristics.policy import LearnedPolicy
    from treetamp.streams.pick import PickStreams
    from treetamp.world.scenario import load_scenario
    from treetamp.world.sim import World

    spec = load_scenario(scene) if isinstance(scene, (str, Path)) else scene
    obj = target or spec.target
    if obj not in {b.name for b in spec.boxes}:
        raise InputError(f"no box {obj!r} in scene {spec.name!r}; boxes: "
                         f"{', '.join(b.name for b in spec.boxes)}", str(scene))
    world = World(spec)
    try:
        policy = LearnedPolicy(world, PickStreams(world))
        try:
            images, _, probs = policy.view(obj)[:3]
        finally:
            policy.close()
    finally:
        world.close()
    import numpy as np

    return {"scene": spec.name, "target": obj, "images": np.asarray(images),
            "windows": (FINE_WINDOW, COARSE_WINDOW),
            "probs": {d: float(p) for d, p in zip(("+z", "+x", "-x", "+y", "-y"), probs)}}


def draw_features(view: dict, out: str | Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(12, 4), gridspec_kw={"width_ratios": [1, 1, 0.8]})
    titles = ("fine", "coarse")
    for ax, img, w, title in zip(axes[:2], view["images"], view["windows"], titles):
        # img[u, v]: u along the target's +x, v along +y; show x to the right, y up.
        im = ax.imshow(img.T, origin="lower", cmap="viridis", vmin=float(img.min()),
                       vmax=max(float(img.max()), float(img.min()) + 0.05),
                       extent=(-w / 2, w / 2, -w / 2, w / 2))
        ax.set_title(f"{title}: {w:.2f} m window (height rel. to target bottom)", fontsize=9)
        ax.set_xlabel("target +x [m]")
        ax.set_ylabel("target +y [m]")
        fig.colorbar(im, ax=ax, fraction=0.046, pad=0.04, label="m")
    names = list(view["probs"])
    values = [view["probs"][n] for n in names]
    bars = axes[2].bar(names, values, color=["#1f9d3a" if v >= 0.5 else "#c62828" for v in values])
    for bar, v in zip(bars, values):
        axes[2].text(bar.get_x() + bar.get_width() / 2, v + 0.02, f"{v:.2f}", ha="center", fontsize=9)
    axes[2].set_ylim(0, 1.1)
    axes[2].set_title("P(direction feasible)", fontsize=9)
    fig.suptitle(f"{view['scene']}: what the networks see around {view['target']}")
    fig.tight_layout()
    fig.savefig(out, dpi=100)
    plt.close(fig)


def cmd_features(args) -> int:
    if not str(args.out).lower().endswith(".png"):
        raise InputError("--out must be a .png file", str(args.out))
    view = target_view(args.scene, args.target)
    draw_features(view, args.out)
    probs = ", ".join(f"{d} {p:.2f}" for d, p in view["probs"].items())
    print(f"{view['scene']} / {view['target']}: {probs} -> {args.out}")
    return 0


def add_features_parser(sub):
    p = sub.add_parser("features", help="the object-centred image around the target, with the "
                                        "five predicted direction probabilities")
    p.add_argument("scene", help="built-in scene name or scenario file")
    p.add_argument("--out", required=True, metavar="FILE.png", type=cli_args.out_file)
    p.add_argument("--target", help="box to look at (default: the goal's box)")
    p.set_defaults(func=cmd_features)
    return p
