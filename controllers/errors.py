"""The one exception type for bad parameters and inputs, across the project."""


class InvalidParameter(ValueError):
    """A parameter, scenario field or input outside what is allowed; the message says what is.

    A ``ValueError`` subclass, so code that catches ``ValueError`` keeps working.
    """
