// placeholder, replaced by the demo command
