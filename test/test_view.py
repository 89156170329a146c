"""puma_view's ROS-free parts: the run buffer and its frames, the bag timeline, the playback
clock, the colour scale, the force arrow, the surface boxes, the chunked paths, its parameters
and bag-mode command line; and the scene on a real viser server (no browser). The browser tests
are in test_view_browser.py."""
import numpy as np
import pytest
import yaml

from puma_force_control import geometry
from puma_force_control.parameters import ParameterError
from puma_force_control.rotations import quaternion_to_matrix
from puma_force_control.view import draw
from puma_force_control.view.config import VIEW_PARAMETERS, bag_mode_config, parse_bag_args
from puma_force_control.view.data import (
    NS,
    Playback,
    RunBuffer,
    decimate,
    force_along_desired,
    load_bag,
    path_sampling,
    recorded_sim_parameters,
)

from view_bags import write_bag

MS = 1_000_000


def pressing_run(buffer, steps=1000, dt_ms=2):
    """A run: the tip along y on the wall, pressing 15 N along x from step 100 on."""
    for k in range(steps):
        t = k * dt_ms * MS
        buffer.add_joint_state(t, ("j1", "j2"), (0.001 * k, -0.001 * k))
        buffer.add_tip(t, (0.6, 0.0001 * k, 0.0))
        buffer.add_force(t, (15.0 if k >= 100 else 0.0, 0.0, 0.0))
        if k % 25 == 0:
            buffer.add_desired(t, (15.0, 0.0, 0.0))
            buffer.add_horizon(t, [(t + j * 10 * MS, (0.605, 0.0001 * (k + 5 * j), 0.0))
                                   for j in range(20)])
    return buffer


def test_the_frame_at_a_time_holds_what_was_known_then():
    buffer = pressing_run(RunBuffer(joint_history=True))
    frame = buffer.frame(1.0, window=0.5)
    assert frame.t == 1.0
    assert frame.joints == pytest.approx({"j1": 0.5, "j2": -0.5})
    np.testing.assert_allclose(frame.tip, (0.6, 0.05, 0.0))
    np.testing.assert_allclose(frame.force, (15.0, 0.0, 0.0))
    np.testing.assert_allclose(frame.desired, (15.0, 0.0, 0.0))
    assert len(frame.path) == 501 and frame.path_force[0] == 0.0 and frame.path_force[-1] == 15.0
    # the horizons sent by t = 1.0 reach 0.19 s ahead of their stamps
    assert frame.reference[-1][1] == pytest.approx(0.0001 * (500 + 5 * 19))
    # the plots: the window's samples, the force along F_D, the tip 5 mm in front of the
    # reference
    assert frame.plot_t[0] == pytest.approx(0.5) and frame.plot_t[-1] == pytest.approx(1.0)
    np.testing.assert_allclose(frame.plot_force, 15.0)
    np.testing.assert_allclose(frame.plot_desired, 15.0)
    np.testing.assert_allclose(frame.plot_error, 5.0, atol=1e-6)
    newest = buffer.frame()
    assert newest.t == pytest.approx(1.998) and len(newest.path) == 1000


def test_tip_and_force_are_joined_by_stamp_in_any_arrival_order():
    buffer = RunBuffer()
    for k in range(5):
        buffer.add_tip(k * MS, (k, 0.0, 0.0))
    for k in range(5):
        buffer.add_force(k * MS, (0.0, 0.0, k))
    buffer.add_force(7 * MS, (1.0, 0.0, 0.0))   # its tip never comes: not a sample
    frame = buffer.frame()
    assert len(frame.path) == 5
    np.testing.assert_allclose(frame.path[:, 0], frame.path_force)


def test_a_long_bag_is_shown_from_its_first_sample(tmp_path):
    """Tips and forces are read in stamp order: 3000 of each, none lost (read topic by topic,
    the buffer's bound on unpaired samples kept only the last ~500)."""
    force_at = write_bag(tmp_path / "bag", seconds=60.0)
    timeline = load_bag(tmp_path / "bag")
    assert (timeline.start, timeline.end) == (0.0, pytest.approx(59.98))
    for t in (0.0, 1.0, 20.0, 59.98):
        frame = timeline.buffer.frame(t)
        assert frame.force is not None, t
        assert frame.force[0] == pytest.approx(force_at(t), abs=1e-9)
    assert len(timeline.buffer.frame(59.98).path) > 100


def test_time_going_back_starts_a_new_run():
    buffer = pressing_run(RunBuffer())
    buffer.add_tip(0, (0.1, 0.2, 0.3))
    buffer.add_force(0, (1.0, 0.0, 0.0))
    frame = buffer.frame()
    assert len(frame.path) == 1 and frame.t == 0.0


def test_the_force_along_f_d_and_without_a_set_point():
    force = np.array([[3.0, 4.0, 0.0], [3.0, 4.0, 0.0]])
    desired = np.array([[0.0, 10.0, 0.0], [0.0, 0.0, 0.0]])
    np.testing.assert_allclose(force_along_desired(force, desired), (4.0, 5.0))


def test_decimation_keeps_the_last_sample_and_a_stable_path():
    assert len(range(10)[decimate(10, 4)]) <= 4 and range(10)[decimate(10, 4)][-1] == 9
    a, b = path_sampling(50_001, 20_000), path_sampling(50_100, 20_000)
    assert a[-1] == 50_000 and b[-1] == 50_099
    np.testing.assert_array_equal(a[:-1], b[:len(a) - 1])   # the same samples as it grows
    np.testing.assert_array_equal(path_sampling(5, 20_000), np.arange(5))


def test_the_playback_clock_plays_pauses_scrubs_and_stops_at_the_end():
    clock = Playback(1.0, 3.0, now=100.0)
    assert clock.time(100.5) == 1.5
    clock.set_speed(2.0, now=100.5)
    assert clock.time(101.0) == 2.5
    clock.pause(101.0)
    assert clock.time(150.0) == 2.5 and not clock.playing
    clock.seek(0.0, now=150.0)
    assert clock.time(151.0) == 1.0
    clock.play(151.0)
    assert clock.time(160.0) == 3.0 and not clock.playing   # the end: paused there
    clock.toggle(160.0)                                      # play again: from the start
    assert clock.playing and clock.time(160.0) == 1.0
    with pytest.raises(ValueError):
        clock.set_speed(0.0)


def test_the_colour_scale_and_its_bar_share_their_stops():
    colours = draw.force_colours([0.0, 15.0, 30.0, 99.0], top=30.0)
    assert tuple(colours[0]) == draw.COLOUR_STOPS[0][1]
    assert tuple(colours[2]) == tuple(colours[3]) == draw.COLOUR_STOPS[-1][1]
    assert colours.dtype == np.uint8 and colours.shape == (4, 3)
    bar = draw.colour_bar_html(30.0)
    assert all(f"rgb{tuple(c)}" in bar for _, c in draw.COLOUR_STOPS)
    assert "<span>30</span>" in bar and "<span>0</span>" in bar


def test_the_force_arrow_points_from_the_tip_along_f():
    arrow = draw.force_arrow((0.6, 0.0, 0.1), (15.0, 0.0, 0.0), scale=0.01)
    np.testing.assert_allclose(arrow.end, (0.75, 0.0, 0.1))
    assert arrow.visible and arrow.magnitude == 15.0
    assert not draw.force_arrow((0, 0, 0), (0.01, 0, 0), 0.01).visible


@pytest.mark.parametrize("kind", ["planar", "discontinuous", "planar_slot"])
def test_a_surface_box_has_its_face_where_the_surface_is(kind):
    for surface in geometry.surfaces_for(kind, geometry.TaskPlacement(wall_x=0.5, centre_y=0.1)):
        box = draw.surface_box(surface)
        w, x, y, z = box.wxyz
        R = quaternion_to_matrix((x, y, z, w))
        point, normal, u, v = surface.arrays()
        np.testing.assert_allclose(R[:, 0], normal, atol=1e-12)   # box x: the normal
        # the face's centre is half a thickness in front of the box's centre
        face = box.centre + 0.5 * box.size[0] * normal
        assert np.dot(face - point, normal) == pytest.approx(0.0, abs=1e-12)
        assert surface.penetration(box.centre) == pytest.approx(0.5 * surface.thickness)
        assert box.size[1] == pytest.approx(surface.extent_u[1] - surface.extent_u[0])


def test_chunks_redraw_only_what_changed():
    chunks = draw.Chunks(size=4)
    points = np.column_stack([np.arange(10.0), np.zeros(10), np.zeros(10)])
    drawn, removed = chunks.update(points[:5], np.arange(5.0))
    assert sorted(drawn) == [0, 1] and not removed
    np.testing.assert_array_equal(drawn[1][0][:, 0], (3.0, 4.0))   # overlapping by a point
    drawn, removed = chunks.update(points[:8])
    assert sorted(drawn) == [1, 2] and not removed                 # chunk 0 is unchanged
    drawn, removed = chunks.update(points[:8])
    assert not drawn and not removed
    drawn, removed = chunks.update(points[:3])                     # a scrub back
    assert sorted(drawn) == [0] and removed == [1, 2]
    drawn, removed = chunks.update(points[:1])
    assert not drawn and removed == [0]


def test_segments_of_a_polyline():
    segs, colours = draw.segments(np.arange(9.0).reshape(3, 3), np.zeros((3, 3)))
    assert segs.shape == (2, 2, 3) and colours.shape == (2, 2, 3)
    np.testing.assert_array_equal(segs[1], [[3, 4, 5], [6, 7, 8]])


def test_bag_mode_reads_the_ros_arguments_without_ros(tmp_path):
    params = tmp_path / "run.yaml"
    params.write_text(yaml.safe_dump({
        "/**": {"ros__parameters": {"robot": "xarm6", "surface": "planar"}},
        "puma_view": {"ros__parameters": {"port": 9001}}}))
    bag, values = parse_bag_args(["puma_view", "--bag", "b1", "--ros-args", "--params-file",
                                  str(params), "-p", "window:=2.5", "--log-level", "warn"])
    assert bag == "b1" and values == {"robot": "xarm6", "port": 9001, "window": 2.5}
    config = bag_mode_config(values)
    assert config["port"] == 9001 and config["rate_hz"] == 30.0
    assert set(config) == {spec.name for spec in VIEW_PARAMETERS}
    with pytest.raises(ParameterError, match="rate_hz"):
        bag_mode_config({"rate_hz": 60.0})   # at most 30 Hz
    with pytest.raises(ParameterError, match="unknown"):
        bag_mode_config({"prot": 1})
    with pytest.raises(ValueError, match="unexpected argument"):
        parse_bag_args(["puma_view", "--bgs", "x"])
    assert parse_bag_args(["puma_view", "--ros-args", "-p", "port:=0"]) == (None, {"port": 0})


def test_the_sim_parameters_of_a_bag_come_from_a_params_file_beside_it(tmp_path):
    bag = tmp_path / "bag"
    bag.mkdir()
    assert recorded_sim_parameters(bag, [])[0] is None
    (tmp_path / "params.yaml").write_text(yaml.safe_dump({
        "puma_sim": {"ros__parameters": {"surface": "discontinuous", "mode": "lockstep"}},
        "/**": {"ros__parameters": {"wall_x": 0.5}}}))
    values, source = recorded_sim_parameters(bag, [])
    assert values == {"surface": "discontinuous", "wall_x": 0.5} and "params.yaml" in source


def test_the_scene_draws_a_frame_on_a_real_viser_server():
    from puma_force_control.robots import load_robot
    from puma_force_control.view.scene import ViewScene, load_urdf, slider_step

    model = load_robot("puma560_thesis")
    config = bag_mode_config({"port": 0})
    scene = ViewScene(config, load_urdf(model.urdf), model.task, ["test"])
    try:
        assert scene.url.startswith("http://127.0.0.1:") and not scene.url.endswith(":0")
        scene.set_surfaces(geometry.surfaces_for("discontinuous", model.task), "test")
        assert "wall, corner_wall" in scene.surfaces_note.content
        buffer = RunBuffer()
        names = model.joint_names
        for k in range(600):
            buffer.add_joint_state(k * 2 * MS, names, model.initial_joint_positions)
            buffer.add_tip(k * 2 * MS, (0.6, 0.0001 * k, 0.0))
            buffer.add_force(k * 2 * MS, (15.0, 0.0, 0.0))
            if k % 60 == 0:
                scene.render(buffer.frame())
        assert 'id="puma-view-force">15.00<' in scene.readout.content
        assert scene.label.text == "15.0 N" and scene.arrow.visible
    finally:
        scene.close()
    assert slider_step(0.0008, 0.0, 1.0) == pytest.approx(1e-6)
    assert slider_step(0.0, 0.0, 1e9) == pytest.approx(1e3)


def test_times_are_nanoseconds():
    assert NS == 1_000_000_000


def test_help_prints_the_parameters_and_starts_no_node(ros_env):
    import subprocess

    from ros_helpers import node_command

    done = subprocess.run(node_command("puma_view") + ["--help"], env=ros_env,
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith("usage: puma_view ")
    for spec in VIEW_PARAMETERS:
        assert f"\n  {spec.name} ({spec.type}, default " in done.stdout, spec.name
    assert "viser" not in done.stderr and "[INFO]" not in done.stdout + done.stderr


@pytest.mark.parametrize("robot", ["puma560_thesis", "xarm6", "panda"])
def test_every_robots_urdf_loads_with_its_meshes_from_its_file_and_from_a_bag(robot):
    """The live view reads the model's URDF file, the bag view the recorded /robot_description
    (mesh paths as file:// URLs); xArm6 and Panda have meshes (on main: a TypeError, yourdfpy
    names the mesh fname=)."""
    from rosbags.typesys import Stores, get_typestore

    from puma_force_control.robots import load_robot
    from puma_force_control.tools.robot_topics import RobotTopics
    from puma_force_control.view.scene import load_urdf

    from_file = load_urdf(load_robot(robot).urdf)
    from_bag = load_urdf(RobotTopics(robot, get_typestore(Stores.ROS2_KILTED)).description)
    assert len(from_file.scene.geometry) == len(from_bag.scene.geometry) > 0


def test_gain_sliders_are_logarithmic_with_the_thesis_gains_mid_slider():
    from puma_force_control.view.scene import from_decades, log_slider_range

    for value in (0.0008, 0.01):   # the thesis' admittance kp and ki, declared [0, 1], [0, 10]
        lo, hi = log_slider_range(value, 0.0, 10.0)
        assert (lo + hi) / 2 == pytest.approx(np.log10(value))
        assert (lo, hi) == pytest.approx((np.log10(value) - 1, np.log10(value) + 1))
        assert from_decades((lo + hi) / 2) == pytest.approx(value)
    assert log_slider_range(0.5, 0.0, 1.0) == pytest.approx((np.log10(0.05), 0.0))   # capped
    assert log_slider_range(0.002, 0.001, 1.0)[0] == pytest.approx(-3.0)   # the declared low
    assert log_slider_range(0.0, 0.0, 10.0) == pytest.approx((-2.0, 1.0))  # three decades
    assert log_slider_range(1.0, 0.0, 1.0) == pytest.approx((-1.0, 0.0))
    assert from_decades(np.log10(0.0008) + 0.01) == 0.000819   # 3 significant digits


def test_the_force_plot_spans_at_least_2_n_or_a_tenth_of_f_d():
    # a 0.05 N ripple about 15 N: the plot spans 2 N (not 14.95-15.05 N), F_D in it
    low, high = draw.force_plot_range(15.0 + 0.025 * np.sin(np.arange(100)), np.full(100, 15.0))
    assert high - low == pytest.approx(2.0, abs=0.2) and low < 14.9 and high > 15.1
    low, high = draw.force_plot_range(np.full(10, 50.0), np.full(10, 50.0))   # 10 % of 50 N
    assert high - low == pytest.approx(5.0, abs=0.5) and low < 50.0 < high
    low, high = draw.force_plot_range(np.linspace(0.0, 30.0, 10), np.full(10, 15.0))
    assert low <= 0.0 and high >= 30.0 and high - low < 35.0   # a wide one: its extent
    assert draw.force_plot_range([], []) == (0.0, draw.MIN_FORCE_SPAN)


def test_the_websocket_origin_rule():
    from puma_force_control.view.origin import origin_allowed

    assert origin_allowed("http://localhost:8080", "localhost:8080")
    assert origin_allowed("http://127.0.0.1:8080", "127.0.0.1:8080")
    assert origin_allowed("http://localhost:9000", "localhost:9000")   # an SSH forward
    assert origin_allowed(None, "localhost:8080")                      # no browser page
    assert not origin_allowed("http://evil.example", "localhost:8080")
    assert not origin_allowed("http://localhost:3000", "localhost:8080")   # another local page
    # DNS rebinding: the page's own origin, but not a loopback name
    assert not origin_allowed("http://evil.example:8080", "evil.example:8080")
    assert origin_allowed("http://evil.example:8080", "evil.example:8080",
                          allowed=["http://evil.example:8080/"])
    assert origin_allowed("http://10.0.0.5:8080", "10.0.0.5:8080", bind_host="10.0.0.5")
    assert not origin_allowed("http://10.0.0.5:8080", "10.0.0.5:8080", bind_host="0.0.0.0")
    assert not origin_allowed("null", "localhost:8080")


def test_a_websocket_from_a_foreign_origin_is_refused_by_a_real_view_server():
    """A raw websocket client (the websockets package viser serves with): the page's own origin
    gets the panel's messages, a foreign one HTTP 403 and nothing."""
    from websockets.exceptions import InvalidStatus
    from websockets.sync.client import connect

    from puma_force_control.robots import load_robot
    from puma_force_control.view.scene import ViewScene, load_urdf

    model = load_robot("puma560_thesis")
    scene = ViewScene(bag_mode_config({"port": 0}), load_urdf(model.urdf), model.task, ["test"])
    try:
        port = scene.server.get_port()
        uri = f"ws://127.0.0.1:{port}"
        protocols = ["viser-v" + __import__("viser").__version__]
        with connect(uri, origin=f"http://127.0.0.1:{port}", subprotocols=protocols,
                     open_timeout=30) as ws:
            assert ws.recv(timeout=30)   # the scene and the panel come
        with pytest.raises(InvalidStatus) as refused:
            connect(uri, origin="http://evil.example", subprotocols=protocols, open_timeout=30)
        assert refused.value.response.status_code == 403
        assert scene.refused_origins == ["http://evil.example"]
    finally:
        scene.close()


def test_a_finished_live_page_turns_into_a_timeline_on_a_real_viser_server():
    from puma_force_control.robots import load_robot
    from puma_force_control.view.scene import Controls, ViewScene, load_urdf

    class NoControls(Controls):
        laws = ("admittance", "hybrid")

        def gains(self, law):
            return []

    model = load_robot("puma560_thesis")
    scene = ViewScene(bag_mode_config({"port": 0}), load_urdf(model.urdf), model.task, ["test"],
                      controls=NoControls())
    try:
        buffer = pressing_run(RunBuffer(joint_history=True))
        scene.render(buffer.frame())
        playback = Playback(buffer.start_time, buffer.latest_time, playing=False)
        playback.seek(playback.end)
        scene.show_timeline(playback, "the task is done")
        assert scene.controls is None and scene.timeline is playback
        scene.render(buffer.frame(playback.time()))
        assert scene.play_button.label == "Replay"   # at the end: a play starts it again
        assert scene.time_slider.max == pytest.approx(buffer.latest_time)
        scene._toggle()
        assert playback.playing and playback.time() < 0.5 and scene.play_button.label == "Pause"
    finally:
        scene.close()


def test_a_law_picked_on_the_page_stays_until_the_controller_reports_another():
    """The dropdown is built once; a pick rebuilds only the gains, once; the controller's old
    report (it switches at its next joint state) does not turn the pick back."""
    from types import SimpleNamespace

    from puma_force_control.robots import load_robot
    from puma_force_control.view.scene import Controls, Gain, ViewScene, load_urdf

    class FakeControls(Controls):
        laws = ("admittance", "hybrid")
        asked = []

        def gains(self, law):
            self.asked.append(law)
            return [Gain(f"{law}.kp", 0.5, 0.0, 10.0)]

        def set_algorithm(self, name):
            return ""

    model = load_robot("puma560_thesis")
    controls = FakeControls()
    scene = ViewScene(bag_mode_config({"port": 0}), load_urdf(model.urdf), model.task, ["test"],
                      controls=controls)
    try:
        dropdown = scene.law_dropdown
        buffer = pressing_run(RunBuffer(joint_history=True))
        buffer.set_algorithm("admittance")
        scene.render(buffer.frame())
        assert dropdown.value == "admittance" and controls.asked == ["admittance"]
        dropdown.value = "hybrid"                        # as the page's pick sets it
        scene._on_law(SimpleNamespace(client=object()))  # ... from a browser
        assert "law hybrid: done" in scene.status.content
        sliders = list(scene._gain_handles)
        scene.render(buffer.frame())                     # the controller still says admittance
        assert dropdown.value == "hybrid" and scene._gain_handles == sliders
        buffer.set_algorithm("hybrid")                   # its report of the pick
        scene.render(buffer.frame())
        assert scene.law_dropdown is dropdown and controls.asked == ["admittance", "hybrid"]
        buffer.set_algorithm("admittance")               # switched from elsewhere: followed
        scene.render(buffer.frame())
        assert dropdown.value == "admittance" and controls.asked[-1] == "admittance"
    finally:
        scene.close()
