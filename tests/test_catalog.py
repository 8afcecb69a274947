"""The stitch-type catalog: every type of the paper's Table 1, twisted variants, special and
border stitches, and user types added by dropping in a file or through an entry point."""

from __future__ import annotations

import itertools

import pytest

from stitchmesh import catalog as catalog_module
from stitchmesh.catalog import load_catalog
from stitchmesh.errors import ConfigError

TABLE_1 = {
    (1, 1): ["k", "p"],
    (1, 2): ["kp", "ky", "yk", "py", "yp"],
    (1, 3): ["kpk", "kyk", "yky", "kpy", "ykp", "pkp", "pyp", "ypy", "pky", "ypk"],
    (2, 1): ["d12k", "d21k", "d12p", "d21p"],
    (3, 1): ["d" + "".join(p) + a for a in "kp" for p in itertools.permutations("123")],
}


def test_every_table_1_type_with_its_counts():
    cat = load_catalog()
    for shape, names in TABLE_1.items():
        for name in names:
            st = cat.get(name)
            assert st.shapes == (shape,), name
            assert st.colour.startswith("#") and len(st.colour) == 7
    assert len(TABLE_1[(3, 1)]) == 12


def test_twisted_variants_special_border_and_cable():
    cat = load_catalog()
    for name, twists in (("k_1", (1,)), ("k_-1", (-1,)), ("y_1", (1,)), ("y_-1", (-1,)),
                         ("k_1y", (1, 0)), ("yk_-1", (0, -1)), ("d12k_1", (1,))):
        st = cat.get(name)
        assert st.twists == twists and st.name == name
    assert cat.get("k_1y").shapes == ((1, 2),)
    for name in ("x", "s", "sk"):
        assert cat.get(name).shapes == ((1, 1),)
    assert (0, 1) in cat.get("cast-on").shapes and (1, 1) in cat.get("cast-on").shapes
    assert (1, 0) in cat.get("bind-off").shapes
    assert cat.get("cable").kind == "cable-face"
    assert cat.find("k_2") is None and cat.find("kyy") is None and cat.find("q_1") is None


def test_unknown_name_lists_the_nearest():
    with pytest.raises(ConfigError) as err:
        load_catalog().get("kyy")
    assert "unknown stitch type 'kyy'" in str(err.value) and "ky" in err.value.fix


def test_drop_in_file_adds_a_type(tmp_path, monkeypatch):
    (tmp_path / "mine.toml").write_text(
        'family = "mine"\n[[stitch]]\nname = "bobble"\nbottom = 1\ntop = 1\n'
        'colour = "#ff00ff"\ndescription = "a bobble"\n')
    cat = load_catalog([str(tmp_path)])
    assert cat.get("bobble").rgb() == (255, 0, 255)
    monkeypatch.setenv("STITCHMESH_STITCH_TYPES", str(tmp_path))
    assert "bobble" in load_catalog()


def test_entry_point_adds_a_folder(tmp_path, monkeypatch):
    (tmp_path / "ep.toml").write_text('[[stitch]]\nname = "tuck"\nbottom = 1\ntop = 1\ncolour = "#123456"\n')

    class EP:
        def load(self):
            return lambda: str(tmp_path)

    monkeypatch.setattr(catalog_module, "entry_points",
                        lambda group: [EP()] if group == "stitchmesh.stitch_types" else [])
    assert load_catalog().get("tuck").colour == "#123456"


@pytest.mark.parametrize("text, words", [
    ('[[stitch]]\nname = "a"\nbottom = 4\ntop = 1\ncolour = "#000000"\n', "0 to 3"),
    ('[[stitch]]\nname = "a"\nbottom = 1\ntop = 1\ncolour = "red"\n', "#rrggbb"),
    ('[[stitch]]\nname = "a"\nbottom = 1\ntop = 2\nactions = "k"\ncolour = "#000000"\n', "actions"),
    ('[[stitch]]\nname = "a"\nbotom = 1\ntop = 1\ncolour = "#000000"\n', "unknown key"),
    ('[[stitch]\n', "not valid TOML"),
])
def test_bad_catalog_files_are_refused(tmp_path, text, words):
    (tmp_path / "bad.toml").write_text(text)
    with pytest.raises(ConfigError) as err:
        load_catalog([str(tmp_path)])
    assert words in str(err.value) and "bad.toml" in str(err.value)


# hand-knitting stitches of the Knotty table and the stitch-mesh types that model them
KNOTTY_EQUIVALENTS = {
    "k": "k", "p": "p", "ktbl": "k_1", "ptbl": "p_1", "k2tog": "d12k", "ssk": "d21k",
    "p2tog": "d12p", "ssp": "d21p", "k3tog": "d123k", "sssk": "d321k", "cdd": "d213k",
    "p3tog": "d123p", "kyk": "kyk", "pyp": "pyp",
}


def test_counts_agree_with_the_knotty_stitch_table():
    """Stitches consumed and produced (an independent table, ../shared/data) equal our bottom
    and top course-edge counts."""
    import xml.etree.ElementTree as ET

    from conftest import shared_file

    root = ET.parse(shared_file("knotty-stitch-table", "knotty-stitch.xml")).getroot()
    table = {s.findtext("rs-symbol"): (int(s.findtext("stitches-in")), int(s.findtext("stitches-out")))
             for s in root.iter("stitch")}
    cat = load_catalog()
    for knotty, ours in KNOTTY_EQUIVALENTS.items():
        assert cat.get(ours).shapes == (table[knotty],), (knotty, ours, table[knotty])
