"""What `ros2 param dump` does, in a process of its own: list a node's parameters, then get
every value and every descriptor, each in ONE service call, and print them as JSON.

A process of its own because Fast DDS reads its XML profile (FASTDDS_DEFAULT_PROFILES_FILE)
once per process, before the first participant: the test runs this with the loopback profile
in launch_configs/ while its own peer keeps the default transports.

    python param_dump_client.py DOMAIN_ID /valve_sim           # the dump
    python param_dump_client.py DOMAIN_ID /valve_sim --list    # only the names (`ros2 param list`)
"""

from __future__ import annotations

import json
import sys

from rcl_interfaces.srv import DescribeParameters, GetParameters, ListParameters
from rclpy.parameter import parameter_value_to_python

import harness


def main() -> int:
    domain, node = int(sys.argv[1]), sys.argv[2]
    peer = harness.RosPeer(domain, "param_dump_client")
    try:
        names = list(peer.call(ListParameters, f"{node}/list_parameters", ListParameters.Request()).result.names)
        if sys.argv[3:] == ["--list"]:
            print(json.dumps(names))
            return 0
        values = peer.call(GetParameters, f"{node}/get_parameters", GetParameters.Request(names=names)).values
        descriptors = peer.call(
            DescribeParameters, f"{node}/describe_parameters", DescribeParameters.Request(names=names)
        ).descriptors
        out = {
            "values": {n: parameter_value_to_python(v) for n, v in zip(names, values)},
            "descriptors": {d.name: d.description for d in descriptors},
        }
        print(json.dumps(out))
    finally:
        peer.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
