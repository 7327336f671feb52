"""The sweep report: statistics over seeds, markdown tables, matplotlib plots."""
