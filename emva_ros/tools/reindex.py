"""reindex: rebuild a bag left by a crash (as `ros2 bag reindex` does for rosbag2).

    ros2 run emva_ros reindex BAG [--out NEW_BAG]

BAG is a bag directory (or one .mcap) whose files lack their summary, footer or
metadata.yaml (SIGKILL, power loss). Every message of every complete chunk is kept; each
file gets its summary, footer and rosbag2 record again, the bag its metadata.yaml. In
place by default (the directory is replaced once the rebuilt one is complete), or into
NEW_BAG. Exit 0 when done, 2 when BAG cannot be read or NEW_BAG exists.
"""
from __future__ import annotations

import argparse
import sys

from emva_ros.wire.bag import BagError
from emva_ros.wire.conformance import problems
from emva_ros.wire.reindex import reindex


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog='reindex', description=__doc__.split('\n')[0])
    ap.add_argument('bag', help='bag directory or .mcap file')
    ap.add_argument('--out', help='write the rebuilt bag here (default: in place)')
    args = ap.parse_args(argv if argv is not None else sys.argv[1:])
    try:
        path = reindex(args.bag, args.out)
    except (BagError, OSError) as exc:
        print(f'error: {exc}', file=sys.stderr)
        return 2
    import yaml
    info = yaml.safe_load((path / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    print(f'{path}: {info["message_count"]} messages in {len(info["files"])} file(s)')
    for t in info['topics_with_message_count']:
        print(f'  {t["topic_metadata"]["name"]:28s} {t["message_count"]}')
    for p in problems(path):
        print(f'warning: {p}', file=sys.stderr)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
