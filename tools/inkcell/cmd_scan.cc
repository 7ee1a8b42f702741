// placeholder, replaced by the scan command
