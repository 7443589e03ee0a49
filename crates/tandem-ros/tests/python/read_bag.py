"""Read a rosbag2 directory written by tandem-ros formation with the MCAP project's own ROS 2
reader (mcap-ros2-support, which decodes CDR from the ros2msg schemas stored in the bag),
independently of tandem. Prints one JSON object: per topic, the message count, the type,
and for odometry the first and last positions and twists; the metadata.yaml's counts."""

import json
import os
import sys

from mcap_ros2.reader import read_ros2_messages


def main():
    bag = sys.argv[1]
    mcaps = [f for f in os.listdir(bag) if f.endswith(".mcap")]
    assert len(mcaps) == 1, mcaps
    topics = {}
    for m in read_ros2_messages(os.path.join(bag, mcaps[0])):
        t = topics.setdefault(
            m.channel.topic, {"count": 0, "type": m.schema.name, "first": None, "last": None}
        )
        t["count"] += 1
        msg = m.ros_msg
        if m.schema.name == "nav_msgs/msg/Odometry":
            p = msg.pose.pose.position
            v = [p.x, p.y, msg.twist.twist.linear.x, msg.twist.twist.angular.z]
        elif m.schema.name == "geometry_msgs/msg/TwistStamped":
            v = [msg.twist.linear.x, msg.twist.angular.z, msg.header.frame_id]
        elif m.schema.name == "geometry_msgs/msg/Twist":
            v = [msg.linear.x, msg.angular.z]
        else:
            v = None
        if t["first"] is None:
            t["first"] = v
        t["last"] = v
    meta = open(os.path.join(bag, "metadata.yaml")).read()
    print(json.dumps({"topics": topics, "metadata_has_storage_mcap": "storage_identifier: mcap" in meta}))


if __name__ == "__main__":
    main()
