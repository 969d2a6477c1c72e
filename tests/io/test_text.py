"""User text shown safely (issue 16)."""

from proto_ref.io.text import markup, printable


def test_controls_and_bidi_overrides_become_escapes():
    assert printable("a\x1b[31mb\u202ec\x00\x7f") == "a\\x1b[31mb\\u202ec\\x00\\x7f"
    assert printable("tab\tnew\nline é ✓") == "tab\tnew\nline é ✓"


def test_markup_escapes_rich_tags():
    from rich.console import Console
    from rich.text import Text

    assert Text.from_markup(markup("[/x] a[ [bold]")).plain == "[/x] a[ [bold]"
    Console(file=open("/dev/null", "w")).print(markup("[/x]"))
