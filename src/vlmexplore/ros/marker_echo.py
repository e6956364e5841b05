"""Write what arrives on a MarkerArray topic as one JSON summary line per message (markers.summary).

``python -m vlmexplore.ros.marker_echo --topic /vlmexplore_explorer/markers --out received.jsonl``
runs until Ctrl-C; the tests use it to check the markers on the wire against decisions.jsonl.
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any


def main(argv: list[str] | None = None) -> int:
    from vlmexplore.ros import require_rospy
    from vlmexplore.ros.markers import specs_from_msg, summary

    ap = argparse.ArgumentParser(prog="python -m vlmexplore.ros.marker_echo")
    ap.add_argument("--topic", default="/vlmexplore_explorer/markers")
    ap.add_argument("--out", required=True)
    ap.add_argument("--node-name", default="vlmexplore_marker_echo")
    args, ros_args = ap.parse_known_args(argv)
    rospy = require_rospy()
    from visualization_msgs.msg import MarkerArray

    rospy.init_node(args.node_name, argv=[sys.argv[0], *ros_args])
    fh = open(args.out, "w", encoding="utf-8")  # noqa: SIM115 (closed at shutdown)
    count = [0]

    def on_msg(msg: Any) -> None:
        count[0] += 1
        fh.write(json.dumps({"seq": count[0], **summary(specs_from_msg(msg))}) + "\n")
        fh.flush()

    rospy.Subscriber(args.topic, MarkerArray, on_msg, queue_size=100)
    rospy.loginfo(f"marker_echo: {rospy.resolve_name(args.topic)} -> {args.out}")
    rospy.spin()
    fh.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
