"""The one error type for bad case input."""


class CaseError(ValueError):
    """A case file (or an override) that fesed refuses.

    The message names the file, the key (dotted TOML path), the offending value and what
    is allowed, so that the user can fix it without reading code.
    """

    def __init__(self, file, key, value, allowed, reason=None):
        self.file = str(file) if file is not None else "<case>"
        self.key = key
        self.value = value
        self.allowed = allowed
        self.reason = reason
        super().__init__(self._format())

    def _format(self):
        where = f"{self.file}: " + (f"{self.key}" if self.key else "(file)")
        what = "" if self.value is _MISSING else f" = {self.value!r}"
        reason = f" ({self.reason})" if self.reason else ""
        return f"{where}{what} is not allowed{reason}: {self.allowed}"

    @classmethod
    def from_message(cls, message):
        """An error carrying another rank's verdict word for word."""
        err = cls(None, "", MISSING, "")
        err.args = (message,)
        err._message = message
        return err

    def __str__(self):
        return getattr(self, "_message", None) or super().__str__()


class _Missing:
    def __repr__(self):
        return "<missing>"


#: Marker for "no value" in a CaseError (missing key, unreadable file).
_MISSING = _Missing()
MISSING = _MISSING
