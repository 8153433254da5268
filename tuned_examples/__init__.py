"""The tuned examples: one YAML per appendix table (``rllib train -f tuned_examples/ant.yaml``), installed with the
package as ``rllib_factored.tuned_examples`` so that ``rllib benchmark`` finds them wherever it runs."""
