"""Layout cases found by users of the editors, each once a false TDL002."""

from tdl_core import parse_document


def test_comment_at_column_0_ends_a_file_whose_robot_is_indented() -> None:
    # as in the thesis's rover.tdl, the robot header starts with a space
    doc = parse_document("r.tdl", " robot r:\n\tsetup:\n\t\timport x\n# c\n")
    assert [d.code for d in doc.diagnostics] == []
    assert doc.robots[0].setup.dedented == "import x"


def test_a_real_dedent_below_the_base_is_still_reported() -> None:
    doc = parse_document("r.tdl", "robot r:\n\tsimpleAction a():\n\t\tpass\n  simpleAction b():\n\t\tpass\n")
    assert "TDL002" in [d.code for d in doc.diagnostics]
