"""The commands, side by side (train, evaluate, sweep, report, demo, enjoy, optimize): each
turns what a user asked for into calls of the run library and prints what came of it. No
command imports another."""
