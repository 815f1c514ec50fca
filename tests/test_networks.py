import re
import subprocess
import sys

import pytest

from sumo_svo.networks import ScenarioError, build_network, builtin_scenarios, preflight, scenario_dir, stale_differences

pytestmark = pytest.mark.sumo


def test_builtin_scenarios_are_listed():
    assert {"bottleneck", "merge"} <= set(builtin_scenarios())


@pytest.mark.parametrize("name", ["bottleneck", "merge"])
def test_committed_network_matches_its_sources(name):
    """Rebuilding with netconvert gives the same lanes, shapes, junctions and connections."""
    assert stale_differences(scenario_dir(name)) == []


def test_editing_a_source_without_rebuilding_is_detected(scenario_copy):
    folder = scenario_copy("bottleneck")
    edges = folder / "bottleneck.edg.xml"
    text = re.sub(r'(<edge id="out"[^>]*width=")3.5"', r'\g<1>3.2"', edges.read_text())
    assert 'width="3.2"' in text
    edges.write_text(text)
    diffs = stale_differences(folder)
    assert any("out_0" in d for d in diffs)
    build_network(folder)
    assert stale_differences(folder) == []


def test_netconvert_failure_is_reported_and_leaves_no_output(scenario_copy):
    folder = scenario_copy("merge")
    (folder / "merge.edg.xml").write_text('<edges><edge id="x" from="nowhere" to="junction" numLanes="1"/></edges>')
    out = folder / "rebuilt.net.xml"
    with pytest.raises(ScenarioError, match="(?s)netconvert failed.*nowhere"):
        build_network(folder, out)
    assert not out.exists()


def test_unknown_scenario_names_the_choices():
    with pytest.raises(ScenarioError, match="unknown scenario 'nope'.*bottleneck"):
        scenario_dir("nope")


@pytest.mark.parametrize(
    "content, message",
    [
        ("", "empty"),
        ("<net><edge id='x'>", "cannot load"),  # segfaults libsumo in-process; the subprocess check catches it
        ("<net></net>", "cannot load"),
        ("garbage <<<", "cannot load"),
    ],
)
def test_malformed_network_is_refused_without_crashing_the_process(tmp_path, content, message):
    net = tmp_path / "bad.net.xml"
    net.write_text(content)
    with pytest.raises(ScenarioError, match=message):
        preflight(net)


def test_missing_network_file(tmp_path):
    with pytest.raises(ScenarioError, match="does not exist"):
        preflight(tmp_path / "none.net.xml")


def test_netgen_check_cli_passes_on_committed_networks():
    proc = subprocess.run([sys.executable, "-m", "sumo_svo.cli", "netgen", "--check"], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "bottleneck: up to date" in proc.stdout and "merge: up to date" in proc.stdout
