"""``mipctl animate``: a GIF or MP4 of a saved run (top view beside side view)."""

from __future__ import annotations

import sys
from pathlib import Path

from . import UsageError
from .common import STATE_BOUND, check_memory, check_out_file, floats, integer, positive

SIZE = (800, 400)
MUJOCO_SIZE = (640, 480)


def add_parser(sub):
    p = sub.add_parser("animate", help="animate a saved run (GIF or MP4)",
                       description="Animate a run saved by 'mipctl simulate --out run.csv|run.npz': "
                                   "top view (path, robot, goal) beside a side view (tilt), with a time readout.")
    p.add_argument("run", help="run file: .csv (with its .meta.json) or .npz")
    p.add_argument("--out", required=True, help="video file: .gif (Pillow) or .mp4 (ffmpeg of imageio-ffmpeg)")
    p.add_argument("--speed", type=positive("--speed"), default=1.0,
                   help="simulated seconds per second of video")
    p.add_argument("--fps", type=positive("--fps"), default=25.0, help="frames per second")
    p.add_argument("--goal", default=None, help="goal pose x,y,theta to draw (default: the run's controller goal)")
    p.add_argument("--max-frames", type=integer(1, None), default=3000, help="refuse longer videos")
    p.add_argument("--mujoco", action="store_true",
                   help="also replay the run in the MuJoCo scene to <out stem>_mujoco<suffix> "
                        "(headless EGL; skipped with a note when no OpenGL context is available)")
    p.add_argument("--no-progress", action="store_true", help="no progress lines on stderr")
    return p


def run(args) -> int:
    from ..animate import WRITE_FRAMES, RenderUnavailable, animate, check_fps, frame_bytes, frame_count, render_mujoco
    from ..progress import Progress
    from ..simulate import Result

    src = Path(args.run)
    if src.suffix not in (".csv", ".npz"):
        raise UsageError(f"run {args.run!r}: must end in .csv or .npz")
    if not src.is_file():
        raise UsageError(f"run {args.run!r}: no such file")
    out = check_out_file(args.out, "--out", (".gif", ".mp4"))
    check_fps(args.fps, out.suffix)
    goal = floats(args.goal, 3, "--goal", most=STATE_BOUND) if args.goal is not None else None
    try:
        result = Result.load(src)
    except Exception as exc:  # noqa: BLE001 - a damaged file fails anywhere in zipfile, zlib, numpy, json
        raise UsageError(f"run {args.run!r}: cannot read "
                         f"({str(exc).splitlines()[0] if str(exc) else type(exc).__name__})") from None
    if len(result.t) == 0:
        raise UsageError(f"run {args.run!r}: has no samples")
    n = frame_count(float(result.t[0]), float(result.t[-1]), args.speed, args.fps)
    if n > args.max_frames:
        raise UsageError(f"--fps {args.fps:g} with --speed {args.speed:g}: {n} frames for "
                         f"{float(result.t[-1] - result.t[0]):g} s of run, more than --max-frames {args.max_frames}; "
                         "raise --speed or lower --fps")
    check_memory(frame_bytes(n, SIZE, out.suffix), f"--out {args.out!r}: {n} frames",
                 "raise --speed, lower --fps, or write an .mp4 (streamed)")
    if args.mujoco:
        check_memory(3 * MUJOCO_SIZE[0] * MUJOCO_SIZE[1] * n, f"--mujoco: {n} frames", "raise --speed or lower --fps")
    writing = n * WRITE_FRAMES.get(out.suffix.lower(), 0.0)
    bar = Progress(n, "mipctl animate", "frames", work=n + writing, every=5.0, enabled=not args.no_progress)

    def frames(k: int, total: int) -> None:   # (0: set up, the frames start; total: the file is written)
        bar.status = f"writing {out.name}" if k == total else None
        bar.update(k - bar.done)
    with bar.ticking(10.0):
        path = animate(result, out, speed=args.speed, fps=args.fps, goal=goal, max_frames=args.max_frames,
                       size=SIZE, progress=frames)
    bar.update(0, work=writing, label=f"wrote {path}")
    print(f"wrote {path}")
    if args.mujoco:
        mj_out = out.with_name(out.stem + "_mujoco" + out.suffix)
        try:
            render_mujoco(result, mj_out, speed=args.speed, fps=args.fps, max_frames=args.max_frames,
                          size=MUJOCO_SIZE)
            print(f"wrote {mj_out}")
        except (RenderUnavailable, ImportError) as exc:
            print(f"mipctl animate: MuJoCo video skipped: {exc}", file=sys.stderr)
    return 0
