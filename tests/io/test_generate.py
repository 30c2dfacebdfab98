"""Generated topologies and CSV edge lists (stage 1a): each graph has the structure its name
promises, everything is seeded, and the gains file's record rebuilds the same graph."""

from __future__ import annotations

import numpy as np
import pytest
import yaml
from scipy.spatial.distance import pdist, squareform

from uuvsynth.errors import ConfigError
from uuvsynth.graph.topology import topology_graphs, union_graph
from uuvsynth.io.config import load_topology, parse_topology

from helpers import DATA, EXAMPLES


def build(n: int, **generate):
    return parse_topology({"followers": n, "generate": generate}, "gen.yaml")


def edge_set(top, mode: int = 0) -> set[tuple[int, int]]:
    return {(i, j) for i, j, _ in top.modes[mode].edges}


def degrees(top) -> np.ndarray:
    g = topology_graphs(top)[0]
    return np.asarray(g.degree)


@pytest.mark.parametrize("n", [3, 4, 7, 12])
def test_ring_line_star_complete_structure(n):
    ring, line = build(n, graph="ring", pins=[1]), build(n, graph="line", pins=[1])
    star, complete = build(n, graph="star", pins=[1]), build(n, graph="complete", pins=[1])
    assert len(edge_set(ring)) == n and np.all(degrees(ring) == 2)
    assert edge_set(line) == {(k, k + 1) for k in range(n - 1)}
    assert sorted(degrees(star)) == [1] * (n - 1) + [n - 1]
    assert len(edge_set(complete)) == n * (n - 1) // 2 and np.all(degrees(complete) == n - 1)


def test_grid_has_four_neighbours_inside_and_two_at_corners():
    top = build(12, graph="grid", rows=3, cols=4, pins=[1])
    d = degrees(top).reshape(3, 4)
    assert d[1, 1:3].tolist() == [4, 4] and {d[0, 0], d[0, -1], d[-1, 0], d[-1, -1]} == {2}
    assert len(edge_set(top)) == 3 * 3 + 2 * 4  # rows × (cols−1) + (rows−1) × cols


@pytest.mark.slow
def test_erdos_renyi_pair_index_covers_the_upper_triangle_exactly():
    # probability 1 draws every pair index once: the index → (i, j) map must be a bijection onto i < j
    for n in range(2, 40):
        assert edge_set(build(n, graph="erdos-renyi", probability=1.0, pins=[1])) == {
            (i, j) for i in range(n) for j in range(i + 1, n)}


def test_erdos_renyi_mean_degree_and_seed():
    n, k = 4000, 8.0
    a = build(n, graph="erdos-renyi", mean_degree=k, seed=5, pins={"every": 10})
    # m ~ Binomial(n(n−1)/2, k/(n−1)): mean degree within 4 standard deviations of k
    sd = np.sqrt(n * k / 2) * 2 / n
    assert abs(2 * len(edge_set(a)) / n - k) < 4 * sd
    assert edge_set(a) == edge_set(build(n, graph="erdos-renyi", mean_degree=k, seed=5, pins={"every": 10}))
    assert edge_set(a) != edge_set(build(n, graph="erdos-renyi", mean_degree=k, seed=6, pins={"every": 10}))


def test_random_geometric_links_exactly_the_pairs_within_range():
    n, reach, box = 300, 18.0, [100.0, 80.0, 60.0]
    top = build(n, graph="random-geometric", range=reach, box=box, seed=2, pins={"every": 10})
    # positions are not stored; rebuild them from the documented stream and compare with brute force
    rng = np.random.default_rng(np.random.SeedSequence(2, spawn_key=(0,)))
    pos = rng.uniform(0.0, 1.0, size=(n, 3)) * np.array(box)
    d = squareform(pdist(pos))
    expected = {(i, j) for i, j in zip(*np.nonzero(np.triu(d <= reach, k=1)))}
    assert edge_set(top) == expected


def test_pins_every_nearest_and_list():
    assert [p for p, _ in build(10, graph="ring", pins={"every": 4}).modes[0].pins] == [0, 4, 8]
    assert [p for p, _ in build(10, graph="ring", pins=[3, 7]).modes[0].pins] == [2, 6]
    doc = {"followers": 200, "verify": {"leader": {"start": [50.0, 50.0, 50.0, 0.0, 0.0]}},
           "generate": {"graph": "random-geometric", "range": 30.0, "box": [100, 100, 100], "seed": 1,
                        "pins": {"nearest": 5}}}
    top = parse_topology(doc, "gen.yaml")
    pins = [p for p, _ in top.modes[0].pins]
    pos = np.random.default_rng(np.random.SeedSequence(1, spawn_key=(0,))).uniform(0, 1, (200, 3)) * 100
    dist = np.linalg.norm(pos - 50.0, axis=1)
    assert dist[pins].max() <= np.sort(dist)[4] + 1e-12 and len(pins) == 5


def test_reach_all_pins_every_component_once_more():
    base = dict(graph="random-geometric", range=12.0, box=[200, 200], seed=4)
    without = build(150, **base, pins={"every": 50})
    with_all = build(150, **base, pins={"every": 50, "reach_all": True})
    g = topology_graphs(without)[0]
    assert g.unreachable.size > 0  # the case reach_all is for
    after = topology_graphs(with_all)[0]
    assert after.unreachable.size == 0
    # exactly one added pin per component the first rule left unreached
    unreached = {c.nodes[0] for c in g.components if not c.pinned}
    assert len(with_all.modes[0].pins) == len(without.modes[0].pins) + len(unreached)


def test_dropout_modes_are_seeded_subsets_of_the_base_graph():
    gen = dict(graph="ring", pins={"every": 5}, seed=9, modes={"count": 3, "dropout": 0.4, "dwell": 0.5})
    top = build(60, **gen)
    base = edge_set(build(60, graph="ring", pins={"every": 5}))
    kept = [edge_set(top, k) for k in range(3)]
    assert all(s <= base for s in kept) and len({frozenset(s) for s in kept}) == 3
    assert top.schedule.sequence == (0, 1, 2) and top.schedule.order == "cyclic"
    fraction = 1 - sum(len(s) for s in kept) / (3 * len(base))
    assert abs(fraction - 0.4) < 4 * np.sqrt(0.4 * 0.6 / (3 * len(base)))  # 4 sd of Binomial
    assert kept == [edge_set(build(60, **gen), k) for k in range(3)]  # same seed, same modes
    assert all(m.pins == top.modes[0].pins for m in top.modes)  # the pins stay


def test_edges_file_reads_names_weights_and_comments(tmp_path):
    top = parse_topology({"followers": ["F1", "F2", "F3"], "edges_file": str(DATA / "edges" / "ok.csv"),
                          "leader": ["F1"]}, str(tmp_path / "t.yaml"))
    assert sorted(top.modes[0].edges) == [(0, 1, 1.0), (1, 2, 0.5)]
    assert top.generator == {"edges_file": str(DATA / "edges" / "ok.csv")}


def test_edges_file_relative_to_the_topology_file(tmp_path):
    (tmp_path / "links.csv").write_text("1,2\n2,3,2.0\n3,1  # closes the ring\n")
    (tmp_path / "t.yaml").write_text("followers: 3\nedges_file: links.csv\nleader: [1]\n")
    top = load_topology(tmp_path / "t.yaml")
    assert sorted(top.modes[0].edges) == [(0, 1, 1.0), (0, 2, 1.0), (1, 2, 2.0)]


def test_edges_file_conflicting_weights_named(tmp_path):
    (tmp_path / "links.csv").write_text("1,2,1.0\n2,1,3.0\n")
    with pytest.raises(ConfigError, match=r"edges_file: link 1–2 is listed twice with weights 1 and 3"):
        parse_topology({"followers": 2, "edges_file": "links.csv", "leader": [1]}, str(tmp_path / "t.yaml"))


@pytest.mark.slow
def test_gains_file_record_rebuilds_the_graph(tmp_path):
    from uuvsynth.report.gainsfile import gains_document
    from uuvsynth.study.design import design

    doc = {"followers": 120, "generate": {"graph": "random-geometric", "range": 25.0, "box": [100, 100],
                                          "seed": 11, "weight": 0.5, "pins": {"every": 10, "reach_all": True},
                                          "modes": {"count": 2, "dropout": 0.2, "dwell": 0.4}}}
    top = parse_topology(doc, "gen.yaml")
    gains = yaml.safe_load(yaml.safe_dump(gains_document(design(top))))
    record = dict(gains["topology"]["generator"])
    unmoded = {k: v for k, v in doc["generate"].items() if k != "modes"}
    assert record.pop("links") == len(edge_set(build(120, **unmoded)))
    rebuilt = parse_topology({"followers": 120, "generate": record}, "again.yaml")
    assert [m.edges for m in rebuilt.modes] == [m.edges for m in top.modes]
    assert rebuilt.modes[0].pins == top.modes[0].pins


@pytest.mark.slow
def test_scale_examples_parse_and_reach_every_follower():
    for path in sorted((EXAMPLES / "scale").glob("*.yaml")):
        assert union_graph(topology_graphs(load_topology(path))).unreachable.size == 0, path


@pytest.mark.parametrize("name, message", [("bad_line", "a line is i,j or i,j,weight"),
                                           ("unknown_follower", "unknown follower 'F9'"),
                                           ("bad_weight", "weight 'heavy' is not a number"),
                                           ("negative_weight", "weight must be finite and > 0")])
def test_edges_file_errors_name_the_csv_line(name, message):
    with pytest.raises(ConfigError, match=rf"edges_file \(.*{name}\.csv, line 2\): {message}"):
        load_topology(DATA.parent / "bad_configs" / f"edges_file_{name}.yaml")
