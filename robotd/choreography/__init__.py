"""Choreography files: tracks with keyframes and a contact schedule."""

from robotd.choreography.load import Choreography, ContactEvent, load_choreography

__all__ = ["Choreography", "ContactEvent", "load_choreography"]
