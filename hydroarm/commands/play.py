"""``hydroarm play RESULT_DIR``: replay a saved run in MeshCat as a scrubbable animation, or
export it as one self-contained HTML file (``--html FILE``) that plays with no server."""

from __future__ import annotations

from pathlib import Path


def add_parser(sub) -> None:
    p = sub.add_parser("play", help="replay a saved result in MeshCat or export it as HTML", description=__doc__)
    p.add_argument("result", metavar="RESULT_DIR", help="a result folder (from run or compare)")
    p.add_argument("--speed", type=float, default=1.0, help="playback speed factor (default 1)")
    p.add_argument("--port", type=int, default=None, help="MeshCat web port (default: the first free from 7000)")
    p.add_argument("--html", metavar="FILE", help="write a standalone HTML file instead of serving")
    p.add_argument("--fps", type=float, default=None, help="animation frame rate (default 30 for HTML, 60 live)")
    p.set_defaults(func=run)


def run(args) -> int:
    from hydroarm.arm import load_arm
    from hydroarm.errors import ScenarioError
    from hydroarm.sim import load_result
    from hydroarm.sim.simulate import resolve_urdf
    from hydroarm.viz import export_html, play

    if not args.speed > 0:
        raise ScenarioError(f"--speed must be > 0, got {args.speed!r}")
    res = load_result(args.result)
    if len(res) == 0:
        raise ScenarioError(f"{args.result!r} holds no samples (status {res.status}): nothing to play")
    sc = res.scenario
    arm = load_arm(resolve_urdf(sc.plant.urdf or sc.arm.urdf))
    data = (res.t, res.q, res.q_d, res.payload_kg)
    if args.html:
        out = Path(args.html)
        if not out.parent.is_dir():
            what = "is not a folder" if out.parent.exists() else "does not exist"
            raise ScenarioError(f"--html: {str(out.parent)!r} {what}")
        existed = out.exists()
        try:
            out.open("ab").close()  # writable? (before the page is built, which takes seconds)
        except OSError as exc:
            raise ScenarioError(f"--html: cannot write {str(out)!r}: {exc.strerror or exc}") from None
        try:
            path = export_html(arm, *data, out, fps=30.0 if args.fps is None else args.fps, speed=args.speed)
        except BaseException:
            if not existed:
                out.unlink(missing_ok=True)  # no empty page left behind
            raise
        print(f"wrote {path} ({path.stat().st_size / 1e6:.1f} MB): open it in any browser")
        return 0
    pb = play(arm, *data, speed=args.speed, port=args.port, fps=60.0 if args.fps is None else args.fps)
    print(f"playing {args.result} at {pb.url} (Ctrl-C to stop)", flush=True)
    pb.wait()
    return 0
