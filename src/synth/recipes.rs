//! # Recipes for the bundled datasets
