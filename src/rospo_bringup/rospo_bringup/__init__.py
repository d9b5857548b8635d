"""Process launcher and configuration helpers of rospo."""
