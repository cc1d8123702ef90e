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


def test_a_simple_action_with_a_broken_header_stays_in_the_model() -> None:
    """Its syntax error is reported once; references to it are not also unknown (TDL102)."""
    from tdl_core import Workspace

    ws = Workspace()
    ws.set_document("r.tdl", "robot r:\n    simpleAction kick(power, angle)\n        pass\n")
    ws.set_document("t.tdl", 'compositeTask c(lat,lng):\n    task t():\n        kick(args=("1", "2")):\n')
    codes = [(d.file, d.code, d.range.start.line) for d in ws.all_diagnostics()]
    assert codes == [("r.tdl", "TDL001", 1)]
    action = ws.robots()[0].simple_actions[0]
    assert (action.name, [p.name for p in action.parameters]) == ("kick", ["power", "angle"])
    assert (action.name_range.start.line, action.name_range.start.column, action.name_range.end.column) == (1, 17, 21)
    assert [(p.range.start.column, p.range.end.column) for p in action.parameters] == [(22, 27), (29, 34)]
