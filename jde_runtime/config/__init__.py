"""Configuration: parameter files and their ranges, the robot's body, plugins and the schema
registry, what each schema declares to the framework."""
