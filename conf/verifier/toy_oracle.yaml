name: toy_oracle
