"""A Zenoh router standing in for `ros2 run rmw_zenoh_cpp rmw_zenohd`, built on the zenoh
project's own Python binding (eclipse-zenoh, a session in router mode). It listens on the
given endpoints with the given TLS certificate and, optionally, user/password
authentication; prints "ready" once listening, then runs until stdin closes or --seconds.
"""

import argparse
import json
import sys
import threading
import time

import zenoh


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--listen", required=True)
    ap.add_argument("--cert")
    ap.add_argument("--key")
    ap.add_argument("--ca")
    ap.add_argument("--usrpwd-dictionary")
    ap.add_argument("--seconds", type=float, default=120.0)
    a = ap.parse_args()
    conf = zenoh.Config()
    conf.insert_json5("mode", '"router"')
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("listen/endpoints", json.dumps([a.listen]))
    conf.insert_json5("connect/endpoints", "[]")
    if a.cert:
        conf.insert_json5("transport/link/tls/listen_certificate", json.dumps(a.cert))
        conf.insert_json5("transport/link/tls/listen_private_key", json.dumps(a.key))
        conf.insert_json5("transport/link/tls/root_ca_certificate", json.dumps(a.ca))
    if a.usrpwd_dictionary:
        conf.insert_json5("transport/auth/usrpwd/dictionary_file", json.dumps(a.usrpwd_dictionary))
    session = zenoh.open(conf)
    print("ready", flush=True)
    done = threading.Event()

    def wait_stdin():
        sys.stdin.read()
        done.set()

    threading.Thread(target=wait_stdin, daemon=True).start()
    done.wait(a.seconds)
    session.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
