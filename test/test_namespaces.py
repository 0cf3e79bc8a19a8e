"""Two vehicles in one ROS domain, each under its namespace (`landing_run --namespace`): both land,
and neither's nodes publish or subscribe anything of the other's."""

import json
import subprocess
import sys
import time

import pytest

VEHICLES = ("/uav1", "/uav2")
UNKNOWN = "_NODE_NAMESPACE_UNKNOWN_"  # rmw's placeholder until the node's name is discovered
GLOBAL = {"/diagnostics", "/rosout", "/parameter_events", "/tf", "/tf_static"}


def _graph(node):
    """{topic: {(namespace of every node publishing or subscribing it)}} as `ros2 topic info -v` sees it."""
    seen = {}
    for topic, _types in node.get_topic_names_and_types():
        infos = node.get_publishers_info_by_topic(topic) + node.get_subscriptions_info_by_topic(topic)
        # An endpoint whose participant is matched before its node's name is: a discovery moment.
        seen[topic] = {i.node_namespace for i in infos} - {UNKNOWN}
    return seen


def test_two_vehicles_land_at_once_in_one_domain_each_in_its_namespace(tmp_path, ros_env, ros_domain_id,
                                                                       rclpy_context):
    import rclpy

    procs = {}
    for k, ns in enumerate(VEHICLES):
        # Ideal profile, a straight rover path, different seeds: two short landings.
        procs[ns] = subprocess.Popen(
            [sys.executable, "-m", "precland_bringup.landing_run", "--namespace", ns,
             "--domain-id", str(ros_domain_id), "--out", str(tmp_path / ns.strip("/")), "--no-record",
             "--profile", "ideal", "--straight", "--seed", str(3 + k), "--time-limit", "60"],
            env=ros_env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, start_new_session=True)
    node = rclpy.create_node("graph_probe", context=rclpy_context)
    graphs = []
    try:
        # The graph while both fly: sampled until both have finished (event: the processes end).
        while any(p.poll() is None for p in procs.values()):
            graphs.append(_graph(node))
            time.sleep(1.0)
        outputs = {ns: p.communicate(timeout=60)[0] for ns, p in procs.items()}
    finally:
        for p in procs.values():
            if p.poll() is None:
                p.kill()
        node.destroy_node()
    for ns, text in outputs.items():
        result = json.loads((tmp_path / ns.strip("/") / "result.json").read_text())
        assert result["success"] and result["outcome"] == "landed", (ns, text[-3000:])
        assert result["row"]["surface"] == "platform", (ns, result["row"])
    # Every vehicle topic is under exactly one vehicle's namespace, and only that vehicle's nodes
    # (or a global topic's readers) are on it.
    merged = {}
    for g in graphs:
        for topic, namespaces in g.items():
            merged.setdefault(topic, set()).update(namespaces)
    vehicle_topics = {ns: {t for t in merged if t.startswith(ns + "/")} for ns in VEHICLES}
    for ns in VEHICLES:
        for must in ("quad/odom", "quad/wrench_cmd", "landing_planner/state", "landing_target/odom",
                     "camera/image_raw", "clock", "sim/events"):
            assert f"{ns}/{must}" in vehicle_topics[ns], (ns, must, sorted(vehicle_topics[ns]))
        for topic in vehicle_topics[ns]:
            assert merged[topic] <= {ns}, (topic, merged[topic])
    stray = {t for t in merged if not any(t.startswith(ns + "/") for ns in VEHICLES)} - GLOBAL
    assert stray == set(), sorted(stray)  # no /quad/odom, no /clock: nothing left in the root
    # The global topics' users: both vehicles' nodes (and this probe), nobody else.
    assert merged.get("/diagnostics", set()) >= set(VEHICLES), merged.get("/diagnostics")


def test_a_namespace_ros_would_refuse_is_refused_by_name(tmp_path, ros_env):
    done = subprocess.run([sys.executable, "-m", "precland_bringup.landing_run", "--namespace", "/1uav",
                           "--out", str(tmp_path / "x"), "--no-record"],
                          env=ros_env, capture_output=True, text=True, timeout=60)
    assert done.returncode == 2
    assert "--namespace '/1uav'" in done.stderr, done.stderr
    assert not (tmp_path / "x" / "logs").exists()  # refused before any node started


@pytest.mark.parametrize("name,ns,full", [
    ("quad/odom", "/", "/quad/odom"), ("quad/odom", "/uav1", "/uav1/quad/odom"),
    ("quad/odom", "uav1/", "/uav1/quad/odom"), ("/clock", "/uav1", "/clock"),
    ("landing_planner/state", "/a/b", "/a/b/landing_planner/state")])
def test_names_resolve_and_come_back(name, ns, full):
    from precland_common.ros import interfaces as itf
    from rclpy.expand_topic_name import expand_topic_name

    assert expand_topic_name(name, "node", "/" + ns.strip("/")) == full  # what a node resolves
    assert itf.relative_to(full, ns) == name


def test_a_namespaced_clock_reads_back_as_the_worlds_clock():
    from precland_common.ros import interfaces as itf

    assert itf.relative_to("/uav1/clock", "/uav1") == itf.CLOCK
    assert itf.relative_to("/uav2/quad/odom", "/uav1") == "/uav2/quad/odom"  # not ours: as is
    assert itf.relative_to("/diagnostics", "/uav1") == itf.DIAGNOSTICS


def test_a_namespaced_node_takes_its_parameter_file_and_a_bare_key_is_refused(start_node, param_client,
                                                                             tmp_path):
    """rclpy applies a 'dob_controller:' section only to /dob_controller: our files use
    '/**/dob_controller:', and a file that would be silently ignored under a namespace is refused."""
    from precland_common.ros.processes import wait_until

    anywhere = tmp_path / "anywhere.yaml"
    anywhere.write_text("/**/dob_controller:\n  ros__parameters:\n    state_timeout_s: 0.3\n")
    proc = start_node("dob_controller", "dob_controller_node", "--ros-args", "-r", "__ns:=/uav1",
                      "--params-file", str(anywhere))
    assert param_client("uav1/dob_controller").get("state_timeout_s").double_value == 0.3, proc.output()
    bare = tmp_path / "bare.yaml"
    bare.write_text("dob_controller:\n  ros__parameters:\n    state_timeout_s: 0.3\n")
    refused = start_node("dob_controller", "dob_controller_node", "--ros-args", "-r", "__ns:=/uav1",
                         "--params-file", str(bare))
    assert wait_until(lambda: refused.poll() is not None, 30.0) and refused.poll() == 2, refused.output()
    assert "use '/**/dob_controller:'" in refused.output(), refused.output()
