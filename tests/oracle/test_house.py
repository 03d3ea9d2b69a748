"""The house stays as issue 30 left it: no file of a crate imports from a
file that imports from it (directly or around a ring; a module and its own
submodules excepted), and no function of the trainer or of inference is
over 120 lines (tests/support/house.py reads the sources as text)."""

import sys

from conftest import ROOT

sys.path.insert(0, str(ROOT / "tests" / "support"))
import house  # noqa: E402


def test_no_import_circles():
    found = {c: house.circles(house.import_graph(str(ROOT), c)) for c in house.CRATES}
    assert not any(found.values()), found


def test_no_function_over_120_lines_in_train_and_infer():
    long = [f for c in ("train", "infer") for f in house.long_functions(str(ROOT / c / "src"), 120)]
    assert not long, long


def test_the_checker_sees_a_circle(tmp_path):
    # A two-file ring and a long function, so that the tests above can fail.
    src = tmp_path / "train" / "src"
    src.mkdir(parents=True)
    (src / "lib.rs").write_text("pub mod a;\npub mod b;\n")
    (src / "a.rs").write_text("use crate::b::B;\npub struct A;\n")
    (src / "b.rs").write_text("use crate::a::A;\npub struct B;\nfn f() {\n" + "    let x = 1;\n" * 130 + "}\n")
    assert house.circles(house.import_graph(str(tmp_path), "train")) == [["a", "b"]]
    assert [f[2] for f in house.long_functions(str(src), 120)] == ["f"]
