"""Feedback laws u_t (seed 003 eq. 6): PI (eq. 7), ADRC (eq. 8–9), MRAC/I-MRAC constant part (eq. 17)."""

from gcs.control.feedback.adrc import AdrcFeedback, TrackingDifferentiator
from gcs.control.feedback.mrac import IMracFeedback, MracFeedback
from gcs.control.feedback.pi import PiFeedback

__all__ = ["AdrcFeedback", "IMracFeedback", "MracFeedback", "PiFeedback", "TrackingDifferentiator"]
