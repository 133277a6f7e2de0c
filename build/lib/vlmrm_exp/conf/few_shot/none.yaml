# Zero-shot: no examples before the query.
name: none
examples: []
