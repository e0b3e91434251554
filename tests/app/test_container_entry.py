"""The image's two small helpers, run here on real sockets and folders: the entry point
becomes the owner of the report folder (telehaptic/run/container.py), and the healthcheck
sees a listening or bound port in /proc/net without connecting to it."""

import os
import socket

from telehaptic.link.endpoints import free_port
from telehaptic.run.container import IMAGE_USER, program, run_as
from telehaptic.run.healthcheck import bound, main


def test_root_becomes_the_report_folders_owner_and_others_stay_who_they_are(tmp_path):
    folder = tmp_path / "runs"
    folder.mkdir()
    os.chown(folder, 1234, 4321)
    assert run_as(str(folder), uid=0) == (1234, 4321)
    assert run_as(str(tmp_path / "none"), uid=0) == IMAGE_USER  # no report folder: the image's user
    assert run_as(str(folder), uid=1000) is None  # given --user: stays so


def test_the_image_runs_telehaptic_or_a_clusters_dask():
    assert program(["sim", "--map", "map2"]) == ("telehaptic", ["telehaptic", "sim", "--map", "map2"])
    assert program(["dask", "worker", "tls://s:8786"]) == ("dask", ["dask", "worker", "tls://s:8786"])
    assert program([]) == ("telehaptic", ["telehaptic"])
    assert program(["--dask"]) == ("telehaptic", ["telehaptic", "--dask"])


def test_healthcheck_sees_listening_tcp_and_bound_udp_ports_only():
    with socket.socket() as tcp, socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as udp:
        tcp.bind(("127.0.0.1", 0))
        port = tcp.getsockname()[1]
        assert not bound("tcp", port)  # bound, not yet listening
        tcp.listen()
        assert bound("tcp", port) and main(["tcp", str(port)]) == 0
        # a UDP port whose number no TCP socket listens on (another process's may: the two
        # protocols' numbers are separate), then bound: seen as UDP, not as TCP
        for _ in range(20):
            candidate = free_port(socket.SOCK_DGRAM)
            if not bound("tcp", candidate) and not bound("udp", candidate):
                break
        udp.bind(("127.0.0.1", candidate))
        assert bound("udp", candidate) and not bound("tcp", candidate)
    assert main(["tcp", str(port)]) == 1  # closed: unhealthy
    assert main(["sctp", "1"]) == 2
