"""Reference implementations used only as test oracles (issue 28: code only tests use lives
under tests/)."""
