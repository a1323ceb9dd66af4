"""skinlod.terminal: names from files are printed with control characters escaped."""
from skinlod.terminal import printable


def test_control_characters_are_escaped():
    assert printable("\x1b]0;pwned\x07\rname") == "\\x1b]0;pwned\\x07\\x0dname"
    assert printable("a\u202eb\x9bc") == "a\\u202eb\\x9bc"
    assert printable("two\nlines", keep_newlines=True) == "two\nlines"
    assert printable("two\nlines") == "two\\x0alines"
    assert printable("Süße – ok") == "Süße – ok"
