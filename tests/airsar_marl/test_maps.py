from __future__ import annotations

import pickle

import networkx as nx
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from airsar_marl import MapError, load_map, parse_ascii, parse_movingai
from shared_data import shared_maps

MOVINGAI_CHARS = ".GS@OTW"
PASSABLE = set(".GS")


def movingai_text(rows: list[str]) -> str:
    return f"type octile\nheight {len(rows)}\nwidth {len(rows[0])}\nmap\n" + "\n".join(rows) + "\n"


@st.composite
def char_grids(draw, alphabet=MOVINGAI_CHARS, passable=PASSABLE):
    h = draw(st.integers(1, 12))
    w = draw(st.integers(1, 12))
    rows = [draw(st.text(alphabet, min_size=w, max_size=w)) for _ in range(h)]
    r, c = draw(st.integers(0, h - 1)), draw(st.integers(0, w - 1))
    rows[r] = rows[r][:c] + sorted(passable)[0] + rows[r][c + 1:]
    return rows


@given(char_grids())
@settings(max_examples=150, deadline=None)
def test_well_formed_movingai_maps_parse_exactly(rows):
    g = parse_movingai(movingai_text(rows), "gen.map")
    expected = {(r, c) for r, row in enumerate(rows) for c, ch in enumerate(row) if ch in PASSABLE}
    assert set(g.nodes) == expected
    assert g.graph["shape"] == (len(rows), len(rows[0]))
    for (r0, c0), (r1, c1) in g.edges:
        assert abs(r0 - r1) + abs(c0 - c1) == 1
    # every 4-neighbour pair of passable cells is an edge
    for r, c in expected:
        for nb in ((r + 1, c), (r, c + 1)):
            assert g.has_edge((r, c), nb) == (nb in expected)


@given(char_grids(alphabet=".#@DRT", passable={"."}))
@settings(max_examples=100, deadline=None)
def test_well_formed_ascii_maps_parse_with_markers(rows):
    g = parse_ascii("\n".join(rows) + "\n", "gen.txt")
    free = {(r, c) for r, row in enumerate(rows) for c, ch in enumerate(row) if ch in ".DRT"}
    assert set(g.nodes) == free
    for ch, role in (("D", "drone"), ("R", "responder"), ("T", "target")):
        assert sorted(g.graph["markers"][role]) == sorted(
            (r, c) for r, row in enumerate(rows) for c, x in enumerate(row) if x == ch)


def _error(text: str, parser=parse_movingai) -> MapError:
    with pytest.raises(MapError) as info:
        parser(text, "bad.map")
    return info.value


@given(char_grids(), st.data())
@settings(max_examples=100, deadline=None)
def test_ragged_row_names_its_line(rows, data):
    width = len(rows[0])
    k = data.draw(st.integers(0, len(rows) - 1))
    longer = data.draw(st.booleans()) or width == 1
    ragged = list(rows)
    ragged[k] = rows[k] + "." if longer else rows[k][:-1]
    text = f"type octile\nheight {len(rows)}\nwidth {width}\nmap\n" + "\n".join(ragged) + "\n"
    err = _error(text)
    assert err.line == 5 + k
    assert err.problem == (f"ragged row: {len(ragged[k])} characters where the map is "
                           f"{width} wide")


def test_ragged_row_error_points_at_the_row():
    text = "type octile\nheight 3\nwidth 4\nmap\n....\n...\n....\n"
    err = _error(text)
    assert (err.line, err.problem) == (6, "ragged row: 3 characters where the map is 4 wide")
    assert str(err) == "bad.map:6: ragged row: 3 characters where the map is 4 wide"


@given(char_grids(), st.data(), st.sampled_from("xZ#!9 ~é"))
@settings(max_examples=100, deadline=None)
def test_unknown_character_names_line_and_column(rows, data, bad):
    r = data.draw(st.integers(0, len(rows) - 1))
    c = data.draw(st.integers(0, len(rows[0]) - 1))
    rows = list(rows)
    rows[r] = rows[r][:c] + bad + rows[r][c + 1:]
    err = _error(movingai_text(rows))
    first_bad = min(i for i, ch in enumerate(rows[r]) if ch not in MOVINGAI_CHARS)
    assert (err.line, err.column) == (5 + r, first_bad + 1)
    assert "unknown character" in err.problem


@pytest.mark.parametrize(("text", "line", "fragment"), [
    ("", 1, "bad header"),
    ("typ octile\nheight 1\nwidth 1\nmap\n.\n", 1, "expected 'type <name>'"),
    ("type octile\nheight x\nwidth 1\nmap\n.\n", 2, "is not an integer"),
    ("type octile\nheight 0\nwidth 1\nmap\n", 2, "height must be"),
    ("type octile\nheight 1\nwidth 99999999\nmap\n.\n", 3, "width must be"),
    ("type octile\nheight 1\nwidth 1\nmaps\n.\n", 4, "expected 'map'"),
    ("type octile\nheight 3\nwidth 1\nmap\n.\n.\n", 7, "height 3 but the map has 2 rows"),
    ("type octile\nheight 1\nwidth 2\nmap\n@T\n", None, "no passable cell"),
])
def test_movingai_documented_errors(text, line, fragment):
    err = _error(text)
    assert err.line == line and fragment in err.problem


def test_ascii_documented_errors():
    assert _error("", parse_ascii).problem == "empty map: no rows"
    assert _error("##\n#\n", parse_ascii).line == 2
    assert "no passable cell" in _error("##\n##\n", parse_ascii).problem
    err = _error("..\n.x\n", parse_ascii)
    assert (err.line, err.column) == (2, 2)


@given(st.text(max_size=200))
@settings(max_examples=300, deadline=None)
def test_arbitrary_text_parses_or_raises_map_error(text):
    for parser in (parse_movingai, parse_ascii):
        try:
            g = parser(text, "fuzz")
        except MapError:
            continue
        assert g.number_of_nodes() > 0


@given(st.binary(max_size=120))
@settings(max_examples=100, deadline=None)
def test_arbitrary_bytes_load_or_raise_map_error(tmp_path_factory, raw):
    path = tmp_path_factory.mktemp("maps") / "fuzz.map"
    path.write_bytes(raw)
    try:
        load_map(path)
    except MapError as err:
        assert err.source == str(path)


def test_load_map_file_errors(tmp_path):
    with pytest.raises(MapError, match="no such map file"):
        load_map(tmp_path / "missing.map")
    with pytest.raises(MapError, match="is a directory"):
        load_map(tmp_path)
    bad = tmp_path / "bad.map"
    bad.write_bytes(b"type octile\nheight 1\nwidth 1\nmap\n\xff\n")
    with pytest.raises(MapError, match=r"bad.map:5: non-ASCII byte 0xff"):
        load_map(bad)


def test_crlf_and_missing_final_newline_are_accepted():
    g = parse_movingai("type octile\r\nheight 2\r\nwidth 2\r\nmap\r\n.@\r\n..", "x.map")
    assert set(g.nodes) == {(0, 0), (1, 0), (1, 1)}


def test_map_error_pickles():
    err = MapError("a.map", 3, "ragged row", column=2)
    again = pickle.loads(pickle.dumps(err))
    assert str(again) == str(err) == "a.map:3:2: ragged row"


@pytest.mark.parametrize("path", shared_maps(), ids=lambda p: p.name)
def test_every_shared_map_loads(path):
    g = load_map(path)
    header = path.read_text().split("\n")[:3]
    height, width = int(header[1].split()[1]), int(header[2].split()[1])
    assert g.graph["shape"] == (height, width)
    rows = path.read_text().split("\n")[4:4 + height]
    assert g.number_of_nodes() == sum(row.count(".") for row in rows)
    assert nx.is_connected(g)  # SOURCES.md: every map here is one 4-connected component


def test_shared_maps_present_or_skip(maps_dir):
    assert shared_maps(), f"no .map files under {maps_dir}"
