// placeholder, replaced by the plan command
