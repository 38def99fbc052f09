"""State filters, complementary filters, colour-marker segmentation, RPnP and the relative position observer of the rear UAV."""

__version__ = "0.1.0"
