"""``ratslam2 import bag FILE --odometry TOPIC --image TOPIC --truth TOPIC [--landmarks TOPIC]
[--out FILE.npz | --out FOLDER] [--name NAME] [--odometry-noise CALIBRATION] [--camera-fov DEG]
[--time-base header|log] [--image-size WxH] [--max-truth-gap S]``.

Reads a ROS 1 or ROS 2 bag (:func:`scenarios.rosbag.read_bag`, which states every rule) and
writes it as an episode ``.npz`` that ``ratslam2 compare --scenarios FILE.npz`` replays. Needs
the ``bag`` extra (``pip install 'ratslam2[bag]'``). The module is named ``import_bag`` because
``import`` is a Python keyword; the command is ``import``, its verb ``bag``.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from ratslam2.core.paths import inside, safe_name


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("import", help="import a robot's log (a ROS bag) as an episode")
    verbs = p.add_subparsers(dest="verb", required=True, metavar="SOURCE")
    bag = verbs.add_parser(
        "bag", help="a ROS 1 or ROS 2 bag as an episode .npz (needs: pip install 'ratslam2[bag]')",
        description="Reads odometry (nav_msgs/msg/Odometry), images (sensor_msgs/msg/Image or "
        "CompressedImage), ground truth (nav_msgs/msg/Odometry or geometry_msgs/msg/PoseStamped) "
        "and optionally landmarks (visualization_msgs/msg/MarkerArray, robot frame) from a bag "
        "and writes an episode that `ratslam2 compare --scenarios FILE.npz` replays.")
    bag.add_argument("file", type=Path,
                     help="a ROS 1 .bag, a ROS 2 bag folder, or a .db3/.mcap file")
    bag.add_argument("--odometry", required=True, metavar="TOPIC",
                     help="nav_msgs/msg/Odometry topic")
    bag.add_argument("--image", required=True, metavar="TOPIC",
                     help="sensor_msgs/msg/Image or sensor_msgs/msg/CompressedImage topic")
    bag.add_argument("--truth", required=True, metavar="TOPIC",
                     help="nav_msgs/msg/Odometry or geometry_msgs/msg/PoseStamped topic "
                          "(metrics only)")
    bag.add_argument("--landmarks", default=None, metavar="TOPIC",
                     help="visualization_msgs/msg/MarkerArray topic: landmark positions in the "
                          "robot frame, marker ids as identities")
    bag.add_argument("--out", type=Path, default=None,
                     help="episode .npz to write, or a folder for NAME.npz (default ./NAME.npz)")
    bag.add_argument("--name", default=None, help="scenario name (default: the bag's name)")
    bag.add_argument("--odometry-noise", default=None, metavar="CALIBRATION",
                     help="the odometry's nominal noise from a calibration (shipped name or .toml; "
                          "see `ratslam2 calibrate`); default: unknown, zero")
    bag.add_argument("--camera-fov", type=float, default=90.0, metavar="DEG",
                     help="the camera's horizontal field of view in degrees (default 90)")
    bag.add_argument("--time-base", choices=("header", "log"), default="header",
                     help="a message's time: its header stamp (default) or the time the bag "
                          "recorded it at (for unstamped headers)")
    bag.add_argument("--image-size", default=None, metavar="WxH",
                     help="area-average every kept image to WIDTHxHEIGHT pixels, e.g. 64x48 "
                          "(default: the bag's size); a long log needs far less memory")
    bag.add_argument("--max-truth-gap", type=float, default=1.0, metavar="S",
                     help="the longest gap in seconds between two truth messages that a step may "
                          "be interpolated across (default 1)")
    bag.set_defaults(func=run_bag)


def image_size(text: str | None) -> tuple[int, int] | None:
    """``"WxH"`` as ``(W, H)``; ValueError naming ``--image-size`` otherwise."""
    if text is None:
        return None
    parts = text.lower().split("x")
    if len(parts) != 2 or not all(p.strip().isdigit() and int(p) >= 1 for p in parts):
        raise ValueError(f"--image-size must be WIDTHxHEIGHT in pixels, each >= 1 (e.g. 64x48), "
                         f"got {text!r}")
    return int(parts[0]), int(parts[1])


def output_path(out: Path | None, name: str) -> Path:
    """The file to write: ``out`` if it names a ``.npz``, else ``NAME.npz`` in the folder ``out``
    (default the current one), checked to lie in that folder."""
    if out is not None and out.suffix == ".npz":
        return inside(out.parent, out.name, "--out")
    if out is not None and out.exists() and not out.is_dir():
        raise ValueError(f"--out {str(out)!r} must be a .npz file or a folder")
    return inside(out or Path.cwd(), f"{safe_name(name)}.npz", "--out")


def run_bag(args: argparse.Namespace) -> int:
    from scenarios.rosbag import BagImportConfig, BagTopics, read_bag

    noise = {}
    if args.odometry_noise is not None:
        from scenarios.odometry_model import load_calibration

        noise = {"odometry_noise": load_calibration(args.odometry_noise).noise}
    config = BagImportConfig(camera_field_of_view=math.radians(args.camera_fov),
                             time_base=args.time_base, image_size=image_size(args.image_size),
                             max_truth_gap=args.max_truth_gap, **noise)
    name = args.name or args.file.stem or "bag"
    target = output_path(args.out, name)
    topics = BagTopics(odometry=args.odometry, truth=args.truth, image=args.image,
                       landmarks=args.landmarks)
    episode = read_bag(args.file, topics, config, name=name)
    episode.save(target)
    n_images = 0 if episode.images is None else len(episode.images)
    span = float(episode.times[-1])
    print(f"{args.file}: {len(episode)} steps over {span:.1f} s, {n_images} images, "
          f"{len(episode.landmarks)} landmark readings")
    print(f"wrote {target}; replay it with `ratslam2 compare --scenarios {target}`")
    return 0
