"""Which scenes a run covers: families (generated into the run folder), folders, files.

A family named on the command line is generated with `--count` and `--scene-seed` into
DIR/scenes/FAMILY/, and the trials load those files: the run is reproducible from its
folder alone, and a resumed run reuses the same files. If a file already there differs
from what the generator makes now, the generator changed since the run started and
mixing the two would compare different scenes: that is refused.
"""
from __future__ import annotations

from pathlib import Path
from typing import Iterable

from treetamp.bench.trials import SceneRef
from treetamp.errors import InputError

CLI = "<command line>"


def families() -> tuple[str, ...]:
    try:
        from treetamp.world.generate import FAMILIES
    except ImportError:
        return ()
    return tuple(FAMILIES)


def _generated(family: str, count: int, seed: int, out_dir: Path) -> list[SceneRef]:
    from treetamp.world.generate import generate_scenes
    from treetamp.world.scenario import scene_to_yaml

    folder = out_dir / "scenes" / family
    folder.mkdir(parents=True, exist_ok=True)
    refs = []
    for spec in generate_scenes(family, count, seed):
        path = folder / f"{spec.name}.yaml"
        text = scene_to_yaml(spec)
        if path.is_file():
            if path.read_text(encoding="utf-8") != text:
                raise InputError(f"this scene differs from what `generate {family} --seed {seed}` "
                                 "makes now (the generator changed since this run started); "
                                 "start a new --out folder", str(path))
        else:
            tmp = path.with_suffix(".yaml.tmp")
            tmp.write_text(text, encoding="utf-8")
            tmp.replace(path)
        refs.append(SceneRef(spec.name, spec.family or family, str(path)))
    return refs


def _from_file(path: str) -> SceneRef:
    from treetamp.world.scenario import load_scenario

    spec = load_scenario(path)                  # InputError names the file
    return SceneRef(spec.name, spec.family or "unknown", path)


def resolve_scenes(args: Iterable[str], out_dir: str | Path, count: int, scene_seed: int
                   ) -> list[SceneRef]:
    """SceneRefs for `--scenes` arguments: family names, folders of *.yaml, files, built-ins."""
    out_dir = Path(out_dir)
    fams = families()
    refs: list[SceneRef] = []
    for arg in args:
        p = Path(arg)
        if arg in fams and not p.exists():
            if count < 1:
                raise InputError("--count must be at least 1", CLI)
            refs += _generated(arg, count, scene_seed, out_dir)
        elif p.is_dir():
            files = sorted(p.glob("*.yaml"))
            if not files:
                raise InputError("no *.yaml scene files in this folder", arg)
            refs += [_from_file(str(f)) for f in files]
        elif p.is_file() or not fams or _is_builtin(arg):
            refs.append(_from_file(arg))
        else:
            raise InputError(f"not a family ({', '.join(fams)}), a folder of scene files, "
                             "a scene file or a built-in scene", arg)
    seen: dict[str, str] = {}
    for r in refs:
        if r.name in seen and seen[r.name] != r.path:
            raise InputError(f"two scenes are named {r.name!r} (also in {seen[r.name]}); "
                             "trials are keyed by scene name", r.path)
        seen[r.name] = r.path
    unique = list({r.name: r for r in refs}.values())
    if not unique:
        raise InputError("no scenes to run", CLI)
    return unique


def _is_builtin(name: str) -> bool:
    from treetamp.world.scenario import builtin_names

    return name in builtin_names()
